# Tests of the field models (fieldmaps/): Maxwell residuals, pillbox, coil closed form, reference maps, I/O, beamlines.
photoinj_add_test(NAME test_fieldmaps
  SOURCES test_axis_profile.cpp test_maxwell.cpp test_pillbox.cpp test_coil.cpp test_reference.cpp
          test_astra_io.cpp test_beamline.cpp
  LIBS photoinj::fieldmaps
  LABELS fieldmaps
  SKIPPABLE ReferenceMaps.GunProfile ReferenceMaps.Tesla9CellProfile ReferenceMaps.BuckedSolenoidPair
            ReferenceMaps.AstraFilesLoadAsProfiles)
photoinj_add_test(NAME test_fieldmaps_cli
  SOURCES test_cli.cpp
  LIBS photoinj::fieldmaps photoinj::physics
  LABELS fieldmaps
  NEEDS_EXE)
# Fallbacks for the environment that ctest passes (PHOTOINJ_SOURCE_DIR, PHOTOINJ_EXE), so that the test binaries
# also run by hand from any directory.
foreach(t test_fieldmaps test_fieldmaps_cli)
  target_compile_definitions(${t} PRIVATE PHOTOINJ_FM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                          PHOTOINJ_FM_EXE="$<TARGET_FILE:photoinj>")
endforeach()
