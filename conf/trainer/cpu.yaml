# trainer settings (filled in by the trainer stage)
{}
