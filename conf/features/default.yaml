# features settings (filled in by the features stage)
{}
