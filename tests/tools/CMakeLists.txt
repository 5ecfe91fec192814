photoinj_add_test(NAME test_pipeline SOURCES test_pipeline.cpp
                  LIBS photoinj::common nlohmann_json::nlohmann_json LABELS tools NEEDS_EXE TIMEOUT 900)
# Outputs and limits (docs/formats.md): full disks, refusals, kills at chosen write steps, bounded inputs, and the
# parsers under a seeded mutation loop (slow).
photoinj_add_test(NAME test_outputs_cli SOURCES test_outputs_cli.cpp
                  LIBS photoinj::scans photoinj::surrogate photoinj::common LABELS tools NEEDS_EXE TIMEOUT 900
                  SKIPPABLE FullDisk.ScanResumeOnAFullDiskKeepsTheDatasetAndTheJournal
                            FullDisk.MergeDumpAndTrainOnAFullDiskKeepTheEarlierFiles)
photoinj_add_test(NAME test_kill_cli SOURCES test_kill_cli.cpp
                  LIBS photoinj::scans photoinj::surrogate photoinj::common LABELS tools NEEDS_EXE TIMEOUT 900)
photoinj_add_test(NAME test_limits_cli SOURCES test_limits_cli.cpp
                  LIBS photoinj::scans photoinj::physics photoinj::common LABELS tools NEEDS_EXE TIMEOUT 900)
photoinj_add_test(NAME test_fuzz SOURCES test_fuzz.cpp
                  LIBS photoinj::scans photoinj::surrogate photoinj::physics photoinj::fieldmaps photoinj::common
                  LABELS tools slow TIMEOUT 300)
