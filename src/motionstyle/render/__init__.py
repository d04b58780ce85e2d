"""Pictures of motion: side-by-side previews (MP4/GIF), statistics plots, a browser viewer."""
