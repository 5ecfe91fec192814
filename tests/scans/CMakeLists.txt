# Scans: config, journal, dataset, engine (with a fake point runner), images; then the `photoinj` commands end to end
# with the real tracker (small: few particles, no space charge, to gun_exit), MPI included.
photoinj_add_test(NAME test_scans
  SOURCES test_scan_config.cpp test_journal_dataset.cpp test_scan_engine.cpp test_render.cpp
  LIBS photoinj::scans opencv_core opencv_imgproc opencv_imgcodecs
  LABELS scans)

photoinj_add_test(NAME test_scans_cli
  SOURCES test_scans_cli.cpp
  LIBS photoinj::scans opencv_core opencv_imgproc opencv_imgcodecs
  LABELS scans NEEDS_EXE SKIPPABLE DataKeptInGit.ChecksumsMatchAndEveryFileReadsAsADataset)
# Fallbacks for ctest's environment (PHOTOINJ_EXE, PHOTOINJ_SOURCE_DIR), so the binaries also run by hand.
target_compile_definitions(test_scans_cli PRIVATE PHOTOINJ_SCANS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                  PHOTOINJ_SCANS_EXE="$<TARGET_FILE:photoinj>")
