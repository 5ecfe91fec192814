photoinj_add_test(NAME test_pipeline SOURCES test_pipeline.cpp
                  LIBS photoinj::common nlohmann_json::nlohmann_json LABELS tools NEEDS_EXE TIMEOUT 900)
