# Space-charge solver tests. The internals (integrated Green's function) are tested through
# physics/src/spacecharge_detail.hpp.
photoinj_add_test(NAME test_spacecharge
                  SOURCES test_green.cpp test_fields.cpp test_deposit.cpp
                  LIBS photoinj::physics photoinj::common OpenMP::OpenMP_CXX
                  LABELS spacecharge)
target_include_directories(test_spacecharge PRIVATE ${PROJECT_SOURCE_DIR}/physics/src)

# Space charge coupled to the tracker (simulate()): free expansion, FAST emittance compensation, schedule
# convergence. Minutes: labelled slow.
photoinj_add_test(NAME test_spacecharge_tracking
                  SOURCES test_tracking.cpp
                  LIBS photoinj::physics photoinj::fieldmaps photoinj::common
                  LABELS spacecharge slow
                  TIMEOUT 1200)

# The 1-D sheet model of space-charge-limited emission (physics/sheet_model.hpp): uniform-field limits, convergence,
# the returned fraction in the FAST gun against phase.
photoinj_add_test(NAME test_sheet_model
                  SOURCES test_sheet_model.cpp
                  LIBS photoinj::physics photoinj::fieldmaps photoinj::common
                  LABELS spacecharge)

# Space-charge-limited emission: the tracker on a wide disc against the 1-D sheet model (over the disc, in the gun's
# field at each radius), and the returned fraction at 2000 against 8000 macroparticles. About a minute: slow.
photoinj_add_test(NAME test_cathode_limit
                  SOURCES test_cathode_limit.cpp
                  LIBS photoinj::physics photoinj::fieldmaps photoinj::common
                  LABELS spacecharge slow)
