# Host unit tests of the portable firmware: drivers against register-level chip models, settings
# persistence with power cuts, the application's command handling.
rams_gtest(NAME firmware_drivers_test SOURCES drivers_test.cpp LIBS rams::drivers_models LABELS firmware)
rams_gtest(NAME firmware_settings_test SOURCES settings_store_test.cpp LIBS rams::app LABELS firmware)

# The simulated device from the gateway's side (python3 client speaking the device framing).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
foreach(scenario link calibration faults noise summary corrupt replug)
  add_test(NAME firmware.device_sim.${scenario}
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/device_sim_test.py
            --binary $<TARGET_FILE:rams-device-sim> --scenario ${scenario} --firmware-version ${PROJECT_VERSION})
  set_tests_properties(firmware.device_sim.${scenario} PROPERTIES TIMEOUT 120 LABELS firmware)
endforeach()
rams_gtest(NAME firmware_application_test SOURCES application_test.cpp
           LIBS rams::app rams::sim_feed ENGINE LABELS firmware TIMEOUT 120)
# Calibration as a transaction (proposal, accept, discard, cancel, expiry, weak results) and the direction.
rams_gtest(NAME firmware_calibration_transaction_test SOURCES calibration_transaction_test.cpp
           LIBS rams::app rams::sim_feed ENGINE LABELS firmware TIMEOUT 240)
# Data-ready sampling: driver configuration of the data-ready pins, the sample scheduler.
rams_gtest(NAME firmware_data_ready_drivers_test SOURCES data_ready_drivers_test.cpp LIBS rams::drivers_models
           LABELS firmware)
rams_gtest(NAME firmware_sample_scheduler_test SOURCES sample_scheduler_test.cpp LIBS rams::app LABELS firmware)
# The USB CDC-ACM device against a fake endpoint layer (enumeration, control requests, bulk flow control).
rams_gtest(NAME firmware_usb_test SOURCES usb_control_test.cpp usb_cdc_test.cpp
           LIBS rams::usb rams::app rams::sim_feed ENGINE LABELS firmware)
# The one rate limit of the counted faults (sample_overrun, output_overrun, angle_step).
rams_gtest(NAME firmware_rate_limited_fault_test SOURCES rate_limited_fault_test.cpp LIBS rams::app LABELS firmware)
