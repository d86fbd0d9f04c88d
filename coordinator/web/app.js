// the dashboard's entry point (coordinator/web)
