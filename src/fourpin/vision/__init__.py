"""The in-hand top-view camera: pinhole model (``camera``), image -> cross-section (``contour``)."""
