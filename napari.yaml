name: napari-tissue-cartography
display_name: Tissue Cartography
contributions:
  commands: []
