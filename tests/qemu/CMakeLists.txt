# QEMU and budget tests of the firmware images. Added by device/CMakeLists.txt in the firmware (cross)
# preset only; the host build's tests/ glob reaches this folder too and skips it.
if(NOT CMAKE_CROSSCOMPILING)
  return()
endif()
find_program(RAMS_QEMU qemu-system-arm REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter)
set(script ${CMAKE_CURRENT_SOURCE_DIR}/qemu_device_test.py)
set(images $<TARGET_FILE_DIR:rams-qemu-test>)

add_test(NAME firmware.budget.f411
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_budget.py --size ${CMAKE_SIZE}
          --flash-budget ${RAMS_FIRMWARE_FLASH_BUDGET} --ram-budget ${RAMS_FIRMWARE_RAM_BUDGET}
          $<TARGET_FILE:rams-f411>)
foreach(scenario boot ping calibration commands icount reboot)
  add_test(NAME firmware.qemu.${scenario}
    COMMAND ${Python3_EXECUTABLE} ${script} --qemu ${RAMS_QEMU} --image $<TARGET_FILE:rams-qemu-test>
            --scenario ${scenario} --timeout 60)
  set_tests_properties(firmware.qemu.${scenario} PROPERTIES TIMEOUT 90 LABELS "firmware;qemu")
endforeach()
add_test(NAME firmware.qemu.paced_boot
  COMMAND ${Python3_EXECUTABLE} ${script} --qemu ${RAMS_QEMU} --image $<TARGET_FILE:rams-qemu>
          --scenario boot --paced --timeout 60)
set_tests_properties(firmware.qemu.paced_boot PROPERTIES TIMEOUT 90 LABELS "firmware;qemu")
