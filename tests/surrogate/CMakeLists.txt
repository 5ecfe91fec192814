# The CNN surrogate: gradients, optimizers, training, model files, ONNX export, the train/evaluate/predict commands.
photoinj_add_test(NAME test_surrogate_gradients SOURCES test_gradients.cpp LIBS photoinj::surrogate LABELS surrogate)
photoinj_add_test(NAME test_surrogate_training SOURCES test_training.cpp LIBS photoinj::surrogate LABELS surrogate)
photoinj_add_test(NAME test_surrogate_optimizers SOURCES test_optimizers.cpp LIBS photoinj::surrogate LABELS surrogate)
