site_name: napari-tissue-cartography
site_description: Tissue cartography in napari and Python — mesh a curved tissue, unwrap it, project the volume onto the map, measure in true µm.
repo_url: https://github.com/napari-tissue-cartography/napari-tissue-cartography
edit_uri: ""
docs_dir: docs
site_dir: site
strict: true
hooks:
  - scripts/mkdocs_hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo

markdown_extensions:
  - admonition
  - pymdownx.details
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - scripts/griffe_ntc.py:SharedParameters
              - scripts/griffe_ntc.py:SphinxRoles
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 3
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Widgets:
      - widgets/index.md
      - 1 Load volume: widgets/load.md
      - 2 Segment (pixel classifier): widgets/classifier.md
      - 3 Segment and mesh: widgets/mesh.md
      - 4 UV map: widgets/uv.md
      - 5 Project: widgets/project.md
      - 6 Vertex shading: widgets/shading.md
      - 7 Save: widgets/save.md
      - 8 Time-lapse: widgets/timelapse.md
      - 9 Align and transfer (meshes): widgets/transfer.md
      - 10 Measure: widgets/measure.md
      - 11 Distortion: widgets/distortion.md
      - 12 Tissue flow: widgets/flow.md
  - Examples: gallery.md
  - Guides:
      - Scripting napari: scripting.md
      - Time-lapses: timelapse.md
      - Movies at scale: movies.md
      - Measurements: measure.md
      - Flat and open tissues: tissues.md
      - Tissue flow: flow.md
      - Pixel classifier: classifier.md
      - File formats (PLY, STL, OFF, ilastik, PNG textures): formats.md
      - Bug reports (ntc doctor): doctor.md
  - Reference:
      - Conventions: conventions.md
      - Architecture: architecture.md
      - Reliability: reliability.md
      - Dependencies: dependencies.md
      - Command line: cli.md
      - Python API:
          - api/index.md
          - Types and errors: api/types.md
          - Reading and writing: api/io.md
          - Segmentation and meshes: api/surface.md
          - Mesh helpers: api/mesh.md
          - UV maps: api/uv.md
          - Projection: api/project.md
          - Time-lapses and batches: api/transfer.md
          - Measurements and calculus: api/measure.md
          - Flow: api/flow.md
          - Pixel classifier: api/classifier.md
          - Pipeline and data sets: api/pipeline.md
          - Viewer API: api/viewer.md
  - Benchmarks:
      - benchmarks.md
      - Surface: benchmarks/surface.md
      - UV: benchmarks/uv.md
      - Projection: benchmarks/project.md
      - Transfer: benchmarks/transfer.md
      - Measure: benchmarks/measure.md
      - IO: benchmarks/io.md
  - Changelog: changelog.md
