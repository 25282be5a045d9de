name: ctem-calibration
display_name: CTEM crater counting
contributions:
  commands:
    - id: ctem-calibration.get_reader
      python_name: counting._reader:get_reader
      title: Open a counting package or a DEM
    - id: ctem-calibration.widget
      python_name: counting._widget:CountingWidget
      title: Crater counting
    - id: ctem-calibration.sample
      python_name: counting._sample_data:sample_package
      title: Load the sample counting package
  readers:
    - command: ctem-calibration.get_reader
      accepts_directories: true
      filename_patterns: ["*.tif", "*.tiff", "truth.csv", "*truth*.csv"]
  widgets:
    - command: ctem-calibration.widget
      display_name: Crater counting
  sample_data:
    - command: ctem-calibration.sample
      key: sample-package
      display_name: Synthetic counting package (128 x 128, 10 m pixels)
