"""Dataset implementations (CityNav layout on disk; synthetic in memory) and their file formats."""
