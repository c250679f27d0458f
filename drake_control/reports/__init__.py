"""What a run leaves for people: CSV files and tables (`export`), figures
(`plotting`) and the MeshCat playback page (`playback`)."""
