# synthesis settings (filled in by the synthesis stage)
{}
