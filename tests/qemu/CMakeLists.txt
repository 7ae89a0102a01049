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
            --scenario ${scenario} --timeout 60 --firmware-version ${PROJECT_VERSION})
  set_tests_properties(firmware.qemu.${scenario} PROPERTIES TIMEOUT 90 LABELS "firmware;qemu")
endforeach()
add_test(NAME firmware.qemu.paced_boot
  COMMAND ${Python3_EXECUTABLE} ${script} --qemu ${RAMS_QEMU} --image $<TARGET_FILE:rams-qemu>
          --scenario boot --paced --timeout 60 --firmware-version ${PROJECT_VERSION})
set_tests_properties(firmware.qemu.paced_boot PROPERTIES TIMEOUT 90 LABELS "firmware;qemu")

# The F411's data-ready path (flash vector table entries, EXTI handlers, queue, scheduler) on QEMU's Cortex-M4, the
# interrupts pended in the NVIC on a TIM2 schedule (QEMU models no GPIO edges). Exit status = result.
set(RAMS_BUDGET_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/check_budget.py)  # the size report after the link
rams_firmware_image(rams-qemu-data-ready-test
  LINKER_SCRIPT ${PROJECT_SOURCE_DIR}/device/firmware/linker/qemu-netduinoplus2.ld
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/data_ready_test.cpp ${PROJECT_SOURCE_DIR}/device/board/stm32f411/data_ready.cpp
          ${PROJECT_SOURCE_DIR}/device/board/stm32f4/usart_link.cpp
  DEFINITIONS RAMS_SEMIHOSTING)
# rams_firmware_image() takes its linker folder from the calling directory: point it at the firmware's.
target_link_options(rams-qemu-data-ready-test PRIVATE -L${PROJECT_SOURCE_DIR}/device/firmware/linker)
set_property(TARGET rams-qemu-data-ready-test PROPERTY LINK_DEPENDS
             ${PROJECT_SOURCE_DIR}/device/firmware/linker/qemu-netduinoplus2.ld
             ${PROJECT_SOURCE_DIR}/device/firmware/linker/sections.ld)
add_test(NAME firmware.qemu.data_ready
  COMMAND timeout 60 ${RAMS_QEMU} -M netduinoplus2 -nographic -monitor none -serial null -icount shift=0
          -semihosting-config enable=on,target=native -kernel $<TARGET_FILE:rams-qemu-data-ready-test>)
set_tests_properties(firmware.qemu.data_ready PROPERTIES TIMEOUT 90 LABELS "firmware;qemu")
