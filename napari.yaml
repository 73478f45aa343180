name: napari-tissue-cartography
display_name: Tissue Cartography
visibility: public
categories: ["IO", "Segmentation", "Measurement", "Visualization"]
contributions:
  commands:
    # readers
    - id: napari-tissue-cartography.get_reader
      title: Open meshes (OBJ, PLY, STL, OFF), tif volumes, projections, ilastik maps and movie stores
      python_name: napari_tissue_cartography.viewer._reader:get_reader
    # writers
    - id: napari-tissue-cartography.write_surface_obj
      title: Save a surface as Wavefront OBJ (UV map kept)
      python_name: napari_tissue_cartography.viewer._writer:write_surface_obj
    - id: napari-tissue-cartography.write_projection_tif
      title: Save a projection as ImageJ tif (+ sidecar)
      python_name: napari_tissue_cartography.viewer._writer:write_projection_tif
    # sample data
    - id: napari-tissue-cartography.embryo_sample
      title: Synthetic embryo (membrane, nuclei)
      python_name: napari_tissue_cartography.viewer._sample:embryo_sample
    - id: napari-tissue-cartography.embryo_mesh_sample
      title: Synthetic embryo mesh with UV map
      python_name: napari_tissue_cartography.viewer._sample:embryo_mesh_sample
    # the one dock with every stage, then one widget per stage
    - id: napari-tissue-cartography.dock_widget
      title: Tissue cartography (all stages)
      python_name: napari_tissue_cartography.viewer._dock:TissueCartographyWidget
    - id: napari-tissue-cartography.load_widget
      title: Load volume
      python_name: napari_tissue_cartography.viewer._load_widget:LoadWidget
    - id: napari-tissue-cartography.classifier_widget
      title: Segment (pixel classifier)
      python_name: napari_tissue_cartography.viewer._classifier_widget:ClassifierWidget
    - id: napari-tissue-cartography.mesh_widget
      title: Segment and mesh
      python_name: napari_tissue_cartography.viewer._mesh_widget:MeshWidget
    - id: napari-tissue-cartography.uv_widget
      title: UV map
      python_name: napari_tissue_cartography.viewer._uv_widget:UVWidget
    - id: napari-tissue-cartography.project_widget
      title: Project
      python_name: napari_tissue_cartography.viewer._project_widget:ProjectWidget
    - id: napari-tissue-cartography.shading_widget
      title: Vertex shading
      python_name: napari_tissue_cartography.viewer._shading_widget:ShadingWidget
    - id: napari-tissue-cartography.save_widget
      title: Save
      python_name: napari_tissue_cartography.viewer._save_widget:SaveWidget
    - id: napari-tissue-cartography.timelapse_widget
      title: Time-lapse
      python_name: napari_tissue_cartography.viewer._timelapse_widget:TimelapseWidget
    - id: napari-tissue-cartography.transfer_widget
      title: Align and transfer (meshes)
      python_name: napari_tissue_cartography.viewer._transfer_widget:TransferWidget
    - id: napari-tissue-cartography.measure_widget
      title: Measure
      python_name: napari_tissue_cartography.viewer._measure_widget:MeasureWidget
    - id: napari-tissue-cartography.distortion_widget
      title: Distortion
      python_name: napari_tissue_cartography.viewer._measure_widget:DistortionWidget
    - id: napari-tissue-cartography.flow_widget
      title: Tissue flow
      python_name: napari_tissue_cartography.viewer._flow_widget:FlowWidget
  readers:
    - command: napari-tissue-cartography.get_reader
      filename_patterns: ["*.obj", "*.OBJ", "*.ply", "*.PLY", "*.stl", "*.STL", "*.off", "*.OFF", "*.h5", "*.hdf5", "*.tif", "*.tiff", "*.TIF", "*.TIFF", "*.zarr"]
      accepts_directories: true
  writers:
    - command: napari-tissue-cartography.write_surface_obj
      layer_types: ["surface"]
      filename_extensions: [".obj"]
      display_name: Wavefront OBJ (UV kept)
    - command: napari-tissue-cartography.write_projection_tif
      layer_types: ["image"]
      filename_extensions: [".tif", ".tiff"]
      display_name: Tissue cartography projection
  sample_data:
    - key: embryo
      display_name: Synthetic embryo (membrane, nuclei)
      command: napari-tissue-cartography.embryo_sample
    - key: embryo_mesh
      display_name: Synthetic embryo mesh with UV map
      command: napari-tissue-cartography.embryo_mesh_sample
  widgets:
    - command: napari-tissue-cartography.dock_widget
      display_name: Tissue cartography
    - command: napari-tissue-cartography.load_widget
      display_name: 1 Load volume
    - command: napari-tissue-cartography.classifier_widget
      display_name: 2 Segment (pixel classifier)
    - command: napari-tissue-cartography.mesh_widget
      display_name: 3 Segment and mesh
    - command: napari-tissue-cartography.uv_widget
      display_name: 4 UV map
    - command: napari-tissue-cartography.project_widget
      display_name: 5 Project
    - command: napari-tissue-cartography.shading_widget
      display_name: 6 Vertex shading
    - command: napari-tissue-cartography.save_widget
      display_name: 7 Save
    - command: napari-tissue-cartography.timelapse_widget
      display_name: 8 Time-lapse
    - command: napari-tissue-cartography.transfer_widget
      display_name: 9 Align and transfer (meshes)
    - command: napari-tissue-cartography.measure_widget
      display_name: 10 Measure
    - command: napari-tissue-cartography.distortion_widget
      display_name: 11 Distortion
    - command: napari-tissue-cartography.flow_widget
      display_name: 12 Tissue flow
