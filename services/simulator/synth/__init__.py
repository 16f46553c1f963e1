"""The synthetic city generator: UK-style blocks written in the CityNav file layout."""
