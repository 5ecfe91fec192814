# The CNN surrogate: gradients, optimizers, training, model files, ONNX export, the train/evaluate/predict commands.
photoinj_add_test(NAME test_surrogate_gradients SOURCES test_gradients.cpp LIBS photoinj::surrogate LABELS surrogate)
