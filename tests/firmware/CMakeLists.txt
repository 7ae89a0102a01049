# Host unit tests of the portable firmware: drivers against register-level chip models, settings
# persistence with power cuts, the application's command handling.
rams_gtest(NAME firmware_drivers_test SOURCES drivers_test.cpp LIBS rams::drivers_models LABELS firmware)
rams_gtest(NAME firmware_settings_test SOURCES settings_store_test.cpp LIBS rams::app LABELS firmware)
