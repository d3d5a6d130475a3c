"""The case directory: its layout on disk, its input surfaces and the built-in scenes."""
