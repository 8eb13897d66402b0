# model settings (filled in by the model stage)
{}
