# napari hub metadata (https://github.com/chanzuckerberg/napari-hub/wiki/Customizing-your-plugin's-listing)
visibility: public

summary: >-
  Tissue cartography in napari: mesh a curved tissue from a 3D/4D microscopy volume, unwrap it
  to a UV map, project the volume onto the map in layers along the surface normals, and measure
  in 2D with the map's distortion corrected.

authors:
  - name: napari-tissue-cartography developers

labels:
  ontology: EDAM-BIOIMAGING:alpha06
  terms:
    - Image visualisation
    - Surface rendering
    - Image segmentation
    - Image registration
    - Image feature detection
    - Morphological analysis
    - Time-lapse microscopy
    - Fluorescence microscopy

project_urls:
  Documentation: https://napari-tissue-cartography.github.io/napari-tissue-cartography/
  Source Code: https://github.com/napari-tissue-cartography/napari-tissue-cartography
  Bug Tracker: https://github.com/napari-tissue-cartography/napari-tissue-cartography/issues
  User Support: https://github.com/napari-tissue-cartography/napari-tissue-cartography/issues
  Changelog: https://github.com/napari-tissue-cartography/napari-tissue-cartography/blob/main/CHANGELOG.md
