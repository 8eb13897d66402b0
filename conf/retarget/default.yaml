# retarget settings (filled in by the retarget stage)
{}
