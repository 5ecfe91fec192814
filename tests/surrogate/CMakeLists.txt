# The CNN surrogate: gradients, optimizers, training, model files, ONNX export, the train/evaluate/predict commands.
photoinj_add_test(NAME test_surrogate_gradients SOURCES test_gradients.cpp LIBS photoinj::surrogate LABELS surrogate)
photoinj_add_test(NAME test_surrogate_training SOURCES test_training.cpp LIBS photoinj::surrogate LABELS surrogate)
photoinj_add_test(NAME test_surrogate_optimizers SOURCES test_optimizers.cpp LIBS photoinj::surrogate LABELS surrogate)
photoinj_add_test(NAME test_surrogate_onnx SOURCES test_onnx.cpp LIBS photoinj::surrogate opencv_core opencv_dnn
                  LABELS surrogate SKIPPABLE Onnx.FileIsValidOnnxForTheOnnxChecker)
photoinj_add_test(NAME test_surrogate_ensemble SOURCES test_ensemble.cpp LIBS photoinj::surrogate
                  LABELS surrogate)
photoinj_add_test(NAME test_surrogate_log_targets SOURCES test_log_targets.cpp LIBS photoinj::surrogate
                  LABELS surrogate)
photoinj_add_test(NAME test_surrogate_image_moments SOURCES test_image_moments.cpp LIBS photoinj::surrogate
                  LABELS surrogate)
photoinj_add_test(NAME test_surrogate_mixup SOURCES test_mixup.cpp LIBS photoinj::surrogate LABELS surrogate)
photoinj_add_test(NAME test_surrogate_quarter_turn SOURCES test_quarter_turn.cpp LIBS photoinj::surrogate
                  LABELS surrogate)
photoinj_add_test(NAME test_surrogate_calibration SOURCES test_calibration.cpp LIBS photoinj::surrogate
                  LABELS surrogate)
photoinj_add_test(NAME test_surrogate_model_io SOURCES test_model_io.cpp LIBS photoinj::surrogate LABELS surrogate)
photoinj_add_test(NAME test_surrogate_output_keys SOURCES test_output_keys.cpp LIBS photoinj::surrogate
                  LABELS surrogate)
photoinj_add_test(NAME test_surrogate_accuracy SOURCES test_accuracy.cpp LIBS photoinj::surrogate
                  LABELS surrogate slow)
photoinj_add_test(NAME test_surrogate_cli SOURCES test_cli.cpp LIBS photoinj::surrogate photoinj::physics
                  LABELS surrogate NEEDS_EXE SKIPPABLE Cli.ErrorBreakdownFromPointsCsvEqualsPredictPerPoint)
photoinj_add_test(NAME test_surrogate_optimize SOURCES test_optimize.cpp LIBS photoinj::surrogate LABELS surrogate
                  NEEDS_EXE)
photoinj_add_test(NAME test_surrogate_controller SOURCES test_controller.cpp LIBS photoinj::surrogate opencv_core
                  opencv_dnn LABELS surrogate NEEDS_EXE)
photoinj_add_test(NAME test_shipped_models SOURCES test_shipped_models.cpp LIBS photoinj::surrogate opencv_core
                  opencv_dnn LABELS surrogate)
