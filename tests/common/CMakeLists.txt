photoinj_add_test(NAME test_common SOURCES test_config.cpp test_units.cpp test_h5.cpp test_output.cpp
                  LIBS photoinj::common LABELS common
                  SKIPPABLE FullDisk.AWriteOnAFullFileSystemFailsAndLeavesThePreviousFile)
