# The dashboard: `npm ci` (only when package-lock.json changed) and `npm run build` into web/dist/,
# which rams-server serves (--web-root). Skipped with a message when node/npm are missing.
find_program(RAMS_NPM npm)
find_program(RAMS_NODE node)
if(NOT RAMS_NPM OR NOT RAMS_NODE)
  message(STATUS "web: node/npm not found, the dashboard (web/dist) is not built and the browser tests are skipped")
  return()
endif()
execute_process(COMMAND ${RAMS_NODE} --version OUTPUT_VARIABLE node_version OUTPUT_STRIP_TRAILING_WHITESPACE)
string(REGEX REPLACE "^v" "" node_version "${node_version}")
if(node_version VERSION_LESS "18")
  message(STATUS "web: node ${node_version} is older than 18 (Vite 5 needs 18+), the dashboard is not built")
  return()
endif()

set(RAMS_WEB_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(RAMS_WEB_DIST ${RAMS_WEB_DIR}/dist CACHE INTERNAL "built dashboard served by rams-server")
# node_modules/ is shared by every build dir, so its stamp lives there too: npm ci runs once per lock change.
set(npm_stamp ${RAMS_WEB_DIR}/node_modules/.rams-npm-ci.stamp)
add_custom_command(
  OUTPUT ${npm_stamp}
  COMMAND ${RAMS_NPM} ci --no-audit --no-fund --prefer-offline
  COMMAND ${CMAKE_COMMAND} -E touch ${npm_stamp}
  DEPENDS ${RAMS_WEB_DIR}/package-lock.json ${RAMS_WEB_DIR}/package.json
  WORKING_DIRECTORY ${RAMS_WEB_DIR}
  COMMENT "web: npm ci (package-lock.json changed)"
  VERBATIM)

# The code and bit names of the device protocol (proto/include/rams/proto/code_names.hpp), generated from proto's
# tables into the sources vite reads (format.js imports it): never a copy by hand.
set(RAMS_WEB_NAMES ${RAMS_WEB_DIR}/src/generated/names.json)
add_custom_command(
  OUTPUT ${RAMS_WEB_NAMES}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${RAMS_WEB_DIR}/src/generated
  COMMAND rams-names-json ${RAMS_WEB_NAMES}
  DEPENDS rams-names-json
  COMMENT "web: device protocol names into web/src/generated/names.json"
  VERBATIM)
add_custom_target(rams-web-names DEPENDS ${RAMS_WEB_NAMES})

file(GLOB web_sources CONFIGURE_DEPENDS ${RAMS_WEB_DIR}/src/*.js ${RAMS_WEB_DIR}/src/*.css)
add_custom_command(
  OUTPUT ${RAMS_WEB_DIST}/index.html
  COMMAND ${RAMS_NPM} run build --silent
  DEPENDS ${npm_stamp} ${web_sources} ${RAMS_WEB_NAMES} ${RAMS_WEB_DIR}/index.html ${RAMS_WEB_DIR}/vite.config.js
  WORKING_DIRECTORY ${RAMS_WEB_DIR}
  COMMENT "web: vite build into web/dist"
  VERBATIM)
add_custom_target(rams-web ALL DEPENDS ${RAMS_WEB_DIST}/index.html)
