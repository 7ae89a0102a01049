# tests/web: the dashboard in Debian's chromium (playwright-core) against the real rams-server fed by
# rams-device-sim through rams-gateway, on loopback with ephemeral ports and temp data dirs.
# Screenshots and the exported CSV go to <build>/test-artifacts/web/.
if(NOT TARGET rams-web)
  message(STATUS "tests/web: no dashboard build (node/npm missing): web tests skipped")
  return()
endif()

# The store without a browser (node's own test runner): fast, no processes.
add_test(NAME web_store COMMAND ${RAMS_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/store.test.mjs)
set_tests_properties(web_store PROPERTIES LABELS "browser;web" TIMEOUT 30)
add_test(NAME web_format COMMAND ${RAMS_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/format.test.mjs)
set_tests_properties(web_format PROPERTIES LABELS "browser;web" TIMEOUT 30)
add_test(NAME web_live_connection COMMAND ${RAMS_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/live-connection.test.mjs)
set_tests_properties(web_live_connection PROPERTIES LABELS "browser;web" TIMEOUT 30)

find_program(RAMS_CHROMIUM NAMES chromium chromium-browser)
if(NOT RAMS_CHROMIUM)
  message(STATUS "tests/web: chromium not found: browser tests skipped")
  return()
endif()
set(web_artifacts ${CMAKE_BINARY_DIR}/test-artifacts/web)
foreach(name live calibration tests reconnect layout events limits)
  add_test(NAME web_${name}
    COMMAND ${RAMS_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.test.mjs
      --server $<TARGET_FILE:rams-server> --gateway $<TARGET_FILE:rams-gateway> --sim $<TARGET_FILE:rams-device-sim>
      --web-root ${RAMS_WEB_DIST} --playwright-core ${CMAKE_SOURCE_DIR}/web/node_modules/playwright-core
      --chromium ${RAMS_CHROMIUM} --artifacts ${web_artifacts} --timeout 120)
  set_tests_properties(web_${name} PROPERTIES LABELS browser TIMEOUT 140)
endforeach()
# The calibration proposal against a fake gateway in the test process (node's WebSocket client, behind a flag in
# node 20), so the device's answers (a weak result, the applied one) are scripted.
add_test(NAME web_proposal
  COMMAND ${RAMS_NODE} --experimental-websocket ${CMAKE_CURRENT_SOURCE_DIR}/proposal.test.mjs
    --server $<TARGET_FILE:rams-server> --gateway $<TARGET_FILE:rams-gateway> --sim $<TARGET_FILE:rams-device-sim>
    --web-root ${RAMS_WEB_DIST} --playwright-core ${CMAKE_SOURCE_DIR}/web/node_modules/playwright-core
    --chromium ${RAMS_CHROMIUM} --artifacts ${web_artifacts} --timeout 120)
set_tests_properties(web_proposal PROPERTIES LABELS browser TIMEOUT 140)
