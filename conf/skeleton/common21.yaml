# skeleton settings (filled in by the skeleton stage)
{}
