# train settings (filled in by the train stage)
{}
