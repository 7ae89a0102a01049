# The dashboard: `npm ci` (only when package-lock.json changed) and `npm run build` into web/dist/,
# which rams-server serves (--web-root). Skipped with a message when node/npm are missing.
find_program(RAMS_NPM npm)
find_program(RAMS_NODE node)
if(NOT RAMS_NPM OR NOT RAMS_NODE)
  message(STATUS "web: node/npm not found, the dashboard (web/dist) is not built and the browser tests are skipped")
  return()
endif()

set(RAMS_WEB_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(RAMS_WEB_DIST ${RAMS_WEB_DIR}/dist CACHE INTERNAL "built dashboard served by rams-server")
set(npm_stamp ${CMAKE_CURRENT_BINARY_DIR}/npm-ci.stamp)
add_custom_command(
  OUTPUT ${npm_stamp}
  COMMAND ${RAMS_NPM} ci --no-audit --no-fund --prefer-offline
  COMMAND ${CMAKE_COMMAND} -E touch ${npm_stamp}
  DEPENDS ${RAMS_WEB_DIR}/package-lock.json ${RAMS_WEB_DIR}/package.json
  WORKING_DIRECTORY ${RAMS_WEB_DIR}
  COMMENT "web: npm ci (package-lock.json changed)"
  VERBATIM)

file(GLOB web_sources CONFIGURE_DEPENDS ${RAMS_WEB_DIR}/src/*)
add_custom_command(
  OUTPUT ${RAMS_WEB_DIST}/index.html
  COMMAND ${RAMS_NPM} run build --silent
  DEPENDS ${npm_stamp} ${web_sources} ${RAMS_WEB_DIR}/index.html ${RAMS_WEB_DIR}/vite.config.js
  WORKING_DIRECTORY ${RAMS_WEB_DIR}
  COMMENT "web: vite build into web/dist"
  VERBATIM)
add_custom_target(rams-web ALL DEPENDS ${RAMS_WEB_DIST}/index.html)
