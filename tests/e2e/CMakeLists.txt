# tests/e2e: the real programs (rams-device-sim -> rams-gateway -> rams-server) on loopback, driven by python3
# asyncio scripts (no compile time). Debian's python3 is used because the scripts need python3-websockets.
find_program(RAMS_E2E_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT RAMS_E2E_PYTHON)
  find_program(RAMS_E2E_PYTHON python3 REQUIRED)
endif()

# Debian's nginx for the deploy test: installed, or unpacked by `./rams setup` (not installed as a service).
find_program(RAMS_NGINX nginx PATHS ${PROJECT_SOURCE_DIR}/build/tools/nginx/usr/sbin /usr/sbin NO_DEFAULT_PATH)

set(rams_e2e_env
  RAMS_SERVER=$<TARGET_FILE:rams-server>
  RAMS_GATEWAY=$<TARGET_FILE:rams-gateway>
  RAMS_DEVICE_SIM=$<TARGET_FILE:rams-device-sim>
  PYTHONDONTWRITEBYTECODE=1
  RAMS_NGINX=${RAMS_NGINX}
  E2E_TIMEOUT=170)

function(rams_e2e_test name script)
  add_test(NAME e2e.${name} COMMAND ${RAMS_E2E_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/${script} ${ARGN})
  set_tests_properties(e2e.${name} PROPERTIES LABELS e2e TIMEOUT 180 SKIP_RETURN_CODE 77 ENVIRONMENT "${rams_e2e_env}")
endfunction()

rams_e2e_test(chain test_chain.py)
rams_e2e_test(commands test_commands.py)
rams_e2e_test(bad_input test_bad_input.py)
rams_e2e_test(soak test_soak.py)
# Floods on the 2-core machine: alone, so that its figures are the server's, not the neighbours'. CI runs 30 s of
# them, each flood several rounds; bench/server/README.md's figures come from the full minute (SOAK_SECONDS=60).
set_tests_properties(e2e.soak PROPERTIES RUN_SERIAL TRUE ENVIRONMENT_MODIFICATION "SOAK_SECONDS=set:30")
rams_e2e_test(rudder test_rudder.py)
foreach(fault server-kill gateway-kill link-cut replug corrupt failover)
  rams_e2e_test(fault.${fault} test_faults.py ${fault})
endforeach()
foreach(case server-disk-full gateway-disk-full gateway-kill-times resets small-outbox postgres-restart
             restored-backup restored-backup-before-device)
  rams_e2e_test(durability.${case} test_durability.py ${case})
endforeach()
rams_e2e_test(deploy test_deploy.py)
# Two instances on the fixture's NATS cluster (tests/server/nats_cluster.sh): live data and presence across them.
rams_e2e_test(instances test_instances.py)
# Both kill -9 a node of the fixture's cluster: one at a time, so that two of three nodes stay up.
set_tests_properties(e2e.instances PROPERTIES FIXTURES_REQUIRED nats_cluster TIMEOUT 120 RESOURCE_LOCK nats_test_cluster)
set_property(TEST e2e.instances APPEND PROPERTY ENVIRONMENT RAMS_NATS_CLUSTER=${RAMS_NATS_TEST_CLUSTER})
# Two instances on one PostgreSQL database (the fixture's cluster, a database of the test's own) and the NATS
# cluster: live data of all devices on either, kill -9 of one, its gateway fails over, every sample stored once.
rams_e2e_test(instances.shared-database test_instances_shared.py)
set_tests_properties(e2e.instances.shared-database PROPERTIES FIXTURES_REQUIRED "nats_cluster;pg_cluster" TIMEOUT 150
                     RESOURCE_LOCK nats_test_cluster)
set_property(TEST e2e.instances.shared-database APPEND PROPERTY ENVIRONMENT RAMS_NATS_CLUSTER=${RAMS_NATS_TEST_CLUSTER}
  "RAMS_E2E_PG_URI=postgresql:///postgres?host=${RAMS_PG_TEST_CLUSTER}&user=rams")
