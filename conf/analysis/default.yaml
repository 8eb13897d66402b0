# analysis settings (filled in by the analysis stage)
{}
