# app settings (filled in by the app stage)
{}
