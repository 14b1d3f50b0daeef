cmake_minimum_required(VERSION 3.25)
project(keepout VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
# ISO mode, and no fused multiply-add contraction: the same seed must give the
# same bits in every build type and with any -march
set(CMAKE_CXX_EXTENSIONS OFF)
add_compile_options(-Wall -Wextra -Wpedantic -ffp-contract=off)

option(KEEPOUT_SANITIZE "build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(KEEPOUT_NATIVE "tune for this machine's CPU (-march=native); results stay bit-identical" OFF)
option(KEEPOUT_FUZZ "also build the libFuzzer targets (clang, with KEEPOUT_SANITIZE): scripts/fuzz.sh" OFF)
option(KEEPOUT_TSAN "build with ThreadSanitizer (the tests of the parallel runner)" OFF)
if(KEEPOUT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()
if(KEEPOUT_NATIVE)
  add_compile_options(-march=native)
endif()
# the fuzzers are built in the ASan/UBSan tree, from the same library the
# tests run: its code (and the line readers the fuzzers call) carries
# libFuzzer's coverage counters, which without libFuzzer linked in do nothing
if(KEEPOUT_FUZZ AND NOT (KEEPOUT_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang"))
  message(FATAL_ERROR "KEEPOUT_FUZZ needs clang and KEEPOUT_SANITIZE=ON (cmake --preset asan)")
endif()
function(keepout_fuzz_coverage target)
  if(KEEPOUT_FUZZ)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
endfunction()
# In the sanitizer build the front ends (and, below, the tests' files) are
# compiled without optimisation (three times faster to build with clang, and as
# fully checked): the code they spend their time in, the library's, keeps -O1
function(keepout_sanitized_front_end target)
  if(KEEPOUT_SANITIZE)
    target_compile_options(${target} PRIVATE -O0)
  endif()
endfunction()
# the tests' own files in an optimised build: -O1 (a third faster to compile
# than -O3; the code under test is the library's and the binaries', at -O3)
function(keepout_test_files target)
  if(KEEPOUT_SANITIZE)
    keepout_sanitized_front_end(${target})
  elseif(CMAKE_BUILD_TYPE MATCHES "^(Release|RelWithDebInfo)$")
    target_compile_options(${target} PRIVATE -O1)
  endif()
endfunction()
if(KEEPOUT_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

# The components (docs/INSTALL.md). The core — the simulator, the learners,
# experiments, results, rendering and the keepout command line — needs only
# the small libraries found below. Each other component is AUTO (built when
# its libraries are found, left out with a note saying how to get them), ON
# (required: configuring fails without them) or OFF (left out).
set(KEEPOUT_COMPONENTS VIEWER ROBOTS SSL PYTHON TESTS)
set(KEEPOUT_VIEWER AUTO CACHE STRING "keepout view, the live viewer (SDL2; Debian: libsdl2-dev)")
set(KEEPOUT_ROBOTS AUTO CACHE STRING
    "keepout-robot: camera tracking, the robot loop, NXT over Bluetooth (OpenCV with ArUco, BlueZ; needs SSL)")
set(KEEPOUT_SSL AUTO CACHE STRING "SSL-Vision and grSim over UDP, keepout ssl (protobuf)")
set(KEEPOUT_PYTHON AUTO CACHE STRING "the Python module (pybind11, Python's headers, numpy)")
set(KEEPOUT_TESTS AUTO CACHE STRING "the tests (GoogleTest and GoogleMock; needs SSL)")
foreach(c ${KEEPOUT_COMPONENTS})
  set_property(CACHE KEEPOUT_${c} PROPERTY STRINGS AUTO ON OFF)
  # the old options' spellings (ON meant "when found")
  if(KEEPOUT_${c} MATCHES "^(TRUE|YES|1)$")
    set(KEEPOUT_${c} ON)
  elseif(KEEPOUT_${c} MATCHES "^(FALSE|NO|0)$")
    set(KEEPOUT_${c} OFF)
  endif()
  if(NOT KEEPOUT_${c} MATCHES "^(AUTO|ON|OFF)$")
    message(FATAL_ERROR "KEEPOUT_${c}=${KEEPOUT_${c}}: expected AUTO, ON or OFF")
  endif()
endforeach()
# keepout_component(NAME FOUND WHY): whether component NAME is built (sets
# KEEPOUT_BUILD_NAME), given whether what it needs was found and, if not, why
# and how to get it
function(keepout_component name found why)
  if(KEEPOUT_${name} STREQUAL "OFF")
    set(built OFF)
    set(note "left out (KEEPOUT_${name}=OFF)")
  elseif(found)
    set(built ON)
    set(note "built")
  elseif(KEEPOUT_${name} STREQUAL "ON")
    message(FATAL_ERROR "KEEPOUT_${name}=ON, but ${why}")
  else()
    set(built OFF)
    set(note "left out: ${why}")
  endif()
  set(KEEPOUT_BUILD_${name} ${built} PARENT_SCOPE)
  set_property(GLOBAL APPEND PROPERTY KEEPOUT_SUMMARY "  ${name}: ${note}")
endfunction()
function(keepout_wanted name out)
  if(KEEPOUT_${name} STREQUAL "OFF")
    set(${out} OFF PARENT_SCOPE)
  else()
    set(${out} ON PARENT_SCOPE)
  endif()
endfunction()

find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(ZLIB REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)
include(GNUInstallDirs)
# installed executables find the project's libraries beside them, wherever the
# prefix is moved to (the relocatable tarball)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

# the commit the binary is built from, recorded with every experiment: read at
# every build (not only when CMake configures), so the record follows the tree
add_custom_target(keepout_git_commit
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${CMAKE_BINARY_DIR}/generated/git_commit.h
          -P ${CMAKE_SOURCE_DIR}/cmake/git_commit.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/git_commit.h
  COMMENT "" VERBATIM)

# precompiled headers for the command line's and the tests' files, which
# include CLI11 or GoogleTest and nlohmann/json: each target parses them once,
# not once a file (about 5 s saved a file). Not for the library's files, most
# of them small, which loading the header would slow (docs/RELIABILITY.md). The
# code is the same: every file still includes what it uses.
option(KEEPOUT_PCH "precompile the common headers (faster builds, the same code)" ON)
# unity builds of the front ends' and the tests' files (a few to a unit: each
# instantiates much the same CLI11, json and fmt code); the sanitizer tree
# (asan preset) turns them off and compiles every file alone, which proves that
# each includes what it uses and that no two file-local names collide
option(KEEPOUT_UNITY "compile the front ends' and tests' files a few to a unit" ON)
function(keepout_unity target batch)
  if(KEEPOUT_UNITY)
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE ${batch})
  endif()
endfunction()
set(KEEPOUT_PCH_COMMON <algorithm> <array> <cmath> <cstdint> <filesystem> <fstream> <memory> <span> <sstream>
    <stdexcept> <string> <string_view> <vector> <fmt/format.h> <nlohmann/json.hpp>)
function(keepout_pch target)
  if(KEEPOUT_PCH)
    target_precompile_headers(${target} PRIVATE ${KEEPOUT_PCH_COMMON} ${ARGN})
  endif()
endfunction()

# The core: one static library a module, each declaring the modules below it
# that it uses (docs/ARCHITECTURE.md's layers; a call upwards fails to link),
# and keepout (keepout::keepout), all of them. keepout_module(NAME SOURCES...
# USES modules... PRIVATE libraries...)
set(KEEPOUT_CORE_MODULES geom sim game learn matrix experiment)
function(keepout_module name)
  cmake_parse_arguments(M "" "" "SOURCES;USES;PRIVATE" ${ARGN})
  add_library(keepout_${name} ${M_SOURCES})
  target_include_directories(keepout_${name} PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/include>
                                                    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
  target_compile_features(keepout_${name} PUBLIC cxx_std_20)
  list(TRANSFORM M_USES PREPEND keepout_)
  target_link_libraries(keepout_${name} PUBLIC ${M_USES} fmt::fmt Threads::Threads PRIVATE ${M_PRIVATE})
  set_target_properties(keepout_${name} PROPERTIES EXPORT_NAME ${name})
  keepout_fuzz_coverage(keepout_${name})
endfunction()
keepout_module(geom SOURCES src/geom/geom.cc)
keepout_module(sim SOURCES src/sim/sim.cc src/sim/car.cc src/sim/plan.cc USES geom)
keepout_module(game SOURCES src/game/actions.cc src/game/features.cc src/game/observation.cc src/game/start.cc
               src/game/env.cc src/game/trial.cc USES sim)
keepout_module(learn SOURCES src/learn/agents.cc src/learn/learners.cc src/learn/gibbs.cc src/learn/tiles.cc
               src/learn/tiles_reference.cc src/learn/features.cc src/learn/deep.cc src/learn/checkpoint_frame.cc
               USES game PRIVATE ZLIB::ZLIB)
keepout_module(matrix SOURCES src/matrix/matrix.cc USES learn)
keepout_module(experiment SOURCES src/experiment/config.cc src/experiment/stats.cc src/experiment/replay.cc
               src/experiment/files.cc src/experiment/match.cc src/experiment/runner.cc src/experiment/job.cc src/experiment/oracle.cc
               src/experiment/store.cc src/experiment/store_merge.cc src/experiment/session_log.cc
               src/experiment/rig_fit.cc src/experiment/env_pool.cc
               USES learn PRIVATE tomlplusplus::tomlplusplus ZLIB::ZLIB SQLite::SQLite3 nlohmann_json::nlohmann_json)
add_dependencies(keepout_experiment keepout_git_commit)
target_include_directories(keepout_experiment PRIVATE ${CMAKE_BINARY_DIR}/generated)
add_library(keepout INTERFACE)
target_link_libraries(keepout INTERFACE keepout_experiment keepout_matrix)
# the modules outside the core, each its own library over it (docs/ARCHITECTURE.md):
# render (software drawing, PNG, FreeType) and robot (the NXT protocol, links and
# bricks, the differential-drive controller, the simulated brick; BlueZ)
find_package(PNG REQUIRED)
find_package(Freetype REQUIRED)
add_library(keepout_render src/render/canvas.cc src/render/draw.cc src/render/scene.cc)
target_include_directories(keepout_render PRIVATE src)
target_link_libraries(keepout_render PUBLIC keepout PRIVATE PNG::PNG Freetype::Freetype fmt::fmt)
keepout_fuzz_coverage(keepout_render)
add_library(keepout_robot src/robot/nxt.cc src/robot/nxt_json.cc src/robot/link.cc src/robot/brick.cc
            src/robot/drive.cc src/robot/sim_brick.cc)
target_include_directories(keepout_robot PRIVATE src)
target_link_libraries(keepout_robot PUBLIC keepout nlohmann_json::nlohmann_json PRIVATE fmt::fmt)
keepout_fuzz_coverage(keepout_robot)
# Bluetooth RFCOMM to the NXT bricks is optional (with the robots): without
# BlueZ a brick is reached through a serial device bound with `rfcomm bind`
keepout_wanted(ROBOTS want_robots)
if(want_robots)
  find_path(BLUETOOTH_INCLUDE_DIR bluetooth/rfcomm.h)
  find_library(BLUETOOTH_LIBRARY bluetooth)
endif()
if(NOT want_robots)
  # left out with the robots
elseif(BLUETOOTH_INCLUDE_DIR AND BLUETOOTH_LIBRARY)
  target_compile_definitions(keepout_robot PRIVATE KEEPOUT_HAVE_BLUETOOTH)
  target_link_libraries(keepout_robot PRIVATE ${BLUETOOTH_LIBRARY})
else()
  message(STATUS "BlueZ not found: RFCOMM sockets are not built (apt-get install libbluetooth-dev)")
endif()

# SSL-Vision in, grSim out (src/ssl, docs/ROBOTS.md): the protobuf messages
# generated from proto/ (written from the public .proto files), UDP, and a
# simulated SSL world for tests
keepout_wanted(SSL want_ssl)
if(want_ssl)
  find_package(Protobuf QUIET)
endif()
keepout_component(SSL "${Protobuf_FOUND}" "protobuf not found (apt-get install libprotobuf-dev protobuf-compiler)")
if(KEEPOUT_BUILD_SSL)
add_library(keepout_ssl src/ssl/messages.cc src/ssl/ssl_json.cc src/ssl/udp.cc src/ssl/sim_world.cc src/ssl/gate.cc)
file(GLOB KEEPOUT_PROTOS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/proto/*.proto)
# APPEND_PATH: protoc runs with -I proto/, so the files are named as their
# imports name them (grSim_Commands.proto), as in SSL-Vision and grSim
protobuf_generate(TARGET keepout_ssl LANGUAGE cpp PROTOS ${KEEPOUT_PROTOS} APPEND_PATH
                  PROTOC_OUT_DIR ${CMAKE_BINARY_DIR}/proto)
target_include_directories(keepout_ssl PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
target_include_directories(keepout_ssl SYSTEM PRIVATE ${CMAKE_BINARY_DIR}/proto)
target_link_libraries(keepout_ssl PUBLIC keepout nlohmann_json::nlohmann_json PRIVATE protobuf::libprotobuf fmt::fmt)
keepout_fuzz_coverage(keepout_ssl)
endif()

# ThreadSanitizer: the code that runs threads (the experiment runner's worker
# pool and its store, the simulated bricks' serving threads, the environment's
# copies, the simulated SSL world) under its tests, and nothing else
if(KEEPOUT_TSAN)
  find_package(GTest REQUIRED)
  if(NOT KEEPOUT_BUILD_SSL)
    message(FATAL_ERROR "the ThreadSanitizer tests need the SSL component (protobuf)")
  endif()
  enable_testing()
  include(GoogleTest)
  add_executable(keepout_tsan_tests src/experiment/experiment_test.cc src/robot/robot_test.cc src/game/env_test.cc
                                   src/ssl/ssl_test.cc src/test_main.cc)
  target_include_directories(keepout_tsan_tests PRIVATE src)
  target_link_libraries(keepout_tsan_tests PRIVATE keepout keepout_robot keepout_ssl fmt::fmt nlohmann_json::nlohmann_json SQLite::SQLite3
                        GTest::gmock GTest::gtest)
  target_compile_definitions(keepout_tsan_tests PRIVATE KEEPOUT_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  keepout_pch(keepout_tsan_tests <gtest/gtest.h> <gmock/gmock.h>)
  keepout_test_files(keepout_tsan_tests)
  gtest_discover_tests(keepout_tsan_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  return()
endif()

# the fuzzers: one executable a parser (fuzz/README.md), in the ASan/UBSan tree
if(KEEPOUT_FUZZ AND NOT KEEPOUT_BUILD_SSL)
  message(FATAL_ERROR "KEEPOUT_FUZZ needs the SSL component (fuzz_ssl, fuzz_vision): protobuf")
endif()
if(KEEPOUT_FUZZ)
  foreach(target config replay checkpoint store merge)
    add_executable(fuzz_${target} fuzz/fuzz_${target}.cc)
    target_link_libraries(fuzz_${target} PRIVATE keepout ZLIB::ZLIB SQLite::SQLite3 -fsanitize=fuzzer)
    keepout_fuzz_coverage(fuzz_${target})
  endforeach()
  set(lines_tiles 0)
  set(lines_nxt_encode 1)
  set(lines_nxt_decode 2)
  # the line readers they fuzz, compiled once for the three
  add_library(fuzz_lines_cli OBJECT src/cli/tiles.cc src/cli/nxt.cc src/cli/json_lines.cc src/cli/run_app.cc)
  target_include_directories(fuzz_lines_cli PRIVATE src/cli src)
  target_link_libraries(fuzz_lines_cli PRIVATE keepout keepout_robot CLI11::CLI11 nlohmann_json::nlohmann_json)
  keepout_fuzz_coverage(fuzz_lines_cli)
  foreach(target tiles nxt_encode nxt_decode)
    add_executable(fuzz_${target} fuzz/fuzz_lines.cc $<TARGET_OBJECTS:fuzz_lines_cli>)
    target_compile_definitions(fuzz_${target} PRIVATE KEEPOUT_FUZZ_LINES=${lines_${target}})
    target_include_directories(fuzz_${target} PRIVATE src/cli src)
    target_link_libraries(fuzz_${target} PRIVATE keepout keepout_robot CLI11::CLI11 nlohmann_json::nlohmann_json
                          -fsanitize=fuzzer)
    keepout_fuzz_coverage(fuzz_${target})
  endforeach()
  add_executable(fuzz_ssl fuzz/fuzz_ssl.cc)
  target_include_directories(fuzz_ssl PRIVATE src)
  target_link_libraries(fuzz_ssl PRIVATE keepout_ssl nlohmann_json::nlohmann_json -fsanitize=fuzzer)
  keepout_fuzz_coverage(fuzz_ssl)
  add_executable(fuzz_vision fuzz/fuzz_vision.cc)
  target_link_libraries(fuzz_vision PRIVATE keepout_ssl -fsanitize=fuzzer)
  keepout_fuzz_coverage(fuzz_vision)
endif()

add_executable(keepout_cli src/cli/main.cc src/cli/config.cc src/cli/play.cc src/cli/train.cc src/cli/tiles.cc
  src/cli/matrix.cc src/cli/experiment.cc src/cli/slurm.cc src/cli/status.cc src/cli/results.cc src/cli/challenge.cc src/cli/oracle.cc src/cli/render.cc
  src/cli/view.cc src/cli/bench.cc src/cli/nxt.cc src/cli/ssl.cc src/cli/json_lines.cc src/cli/robot_tool.cc src/cli/run_app.cc src/cli/completion.cc src/cli/fit.cc
  ${CMAKE_BINARY_DIR}/plot_script.cc)
# the plot script goes inside the binary, so keepout plot works wherever it is installed
file(READ ${CMAKE_SOURCE_DIR}/scripts/plot.py KEEPOUT_PLOT_PY)
configure_file(src/cli/plot_script.cc.in ${CMAKE_BINARY_DIR}/plot_script.cc @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS scripts/plot.py)
set_target_properties(keepout_cli PROPERTIES OUTPUT_NAME keepout)
target_compile_definitions(keepout_cli PRIVATE KEEPOUT_VERSION="${PROJECT_VERSION}")
target_include_directories(keepout_cli PRIVATE src/cli src)
# the viewer is optional: without SDL2, keepout view says how to get it and everything else works
keepout_wanted(VIEWER want_viewer)
if(want_viewer)
  find_package(SDL2 QUIET)
endif()
keepout_component(VIEWER "${SDL2_FOUND}" "SDL2 not found: keepout view says how to get it (apt-get install libsdl2-dev)")
if(KEEPOUT_BUILD_VIEWER)
  target_compile_definitions(keepout_cli PRIVATE KEEPOUT_HAVE_SDL2)
  target_link_libraries(keepout_cli PRIVATE SDL2::SDL2)
  set(KEEPOUT_HAVE_SDL2 ON)
endif()
# likewise keepout ssl without the SSL component
if(KEEPOUT_BUILD_SSL)
  target_compile_definitions(keepout_cli PRIVATE KEEPOUT_HAVE_SSL)
  target_link_libraries(keepout_cli PRIVATE keepout_ssl)
endif()
target_link_libraries(keepout_cli PRIVATE keepout keepout_render keepout_robot CLI11::CLI11 nlohmann_json::nlohmann_json
                      SQLite::SQLite3)
keepout_pch(keepout_cli <CLI/CLI.hpp>)
keepout_sanitized_front_end(keepout_cli)
# the command line's files compiled a few to a unit: each instantiates and
# optimises much the same CLI11, json and fmt code, once a unit instead of once a file
keepout_unity(keepout_cli 5)
set_source_files_properties(${CMAKE_BINARY_DIR}/plot_script.cc PROPERTIES SKIP_PRECOMPILE_HEADERS ON)

# the Image Processing Module (overhead camera tracking) is optional: OpenCV
# with its contrib ArUco module (Debian: libopencv-dev libopencv-contrib-dev)
if(want_robots)
  find_package(OpenCV QUIET COMPONENTS core imgproc imgcodecs videoio highgui aruco)
endif()
if(NOT KEEPOUT_BUILD_SSL)
  keepout_component(ROBOTS OFF "they need the SSL component (protobuf: apt-get install libprotobuf-dev protobuf-compiler)")
else()
  keepout_component(ROBOTS "${OpenCV_FOUND}"
    "OpenCV with ArUco not found: keepout track, robot and transfer say how to get it (apt-get install libopencv-dev libopencv-contrib-dev)")
endif()
if(KEEPOUT_BUILD_ROBOTS)
  add_library(keepout_vision src/vision/aruco.cc src/vision/tracking.cc src/vision/camera.cc)
  target_include_directories(keepout_vision PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/include>
                                                   $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
  target_include_directories(keepout_vision SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
  # OpenCV's video and image I/O (videoio, imgcodecs, highgui: about 240
  # shared libraries, a fifth of a second to load) only where they are used:
  # keepout_capture (cameras, videos, image folders) and keepout-robot. The
  # tests link keepout_vision alone, and start in a few milliseconds
  # OpenCV 4.7 moved ArUco's detector into objdetect (src/vision/aruco.cc)
  set(keepout_aruco opencv_aruco)
  if(OpenCV_VERSION VERSION_GREATER_EQUAL 4.7)
    list(APPEND keepout_aruco opencv_objdetect)
  endif()
  target_link_libraries(keepout_vision PUBLIC keepout opencv_core opencv_imgproc ${keepout_aruco}
                        PRIVATE fmt::fmt nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
  # the robot loop (src/loop/: the session, the camera and SSL rigs, robots.toml)
  # over vision, the NXT robots and SSL
  add_library(keepout_loop src/loop/camera_rig.cc src/loop/ssl_rig.cc src/loop/session.cc src/loop/loop_config.cc)
  target_include_directories(keepout_loop PRIVATE src)
  target_link_libraries(keepout_loop PUBLIC keepout_vision keepout_robot keepout_ssl
                        PRIVATE fmt::fmt nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
  set_target_properties(keepout_loop PROPERTIES EXPORT_NAME loop)
  add_library(keepout_capture src/vision/capture.cc)
  target_include_directories(keepout_capture PRIVATE src)
  target_link_libraries(keepout_capture PUBLIC keepout_vision opencv_videoio opencv_imgcodecs PRIVATE fmt::fmt)
  # a second binary, so that keepout does not load OpenCV's libraries at every
  # start; keepout runs it for track and robot (src/cli/robot_tool.cc)
  add_executable(keepout_robot_cli src/cli/robot_main.cc src/cli/robot.cc src/cli/run_app.cc src/cli/completion.cc)
  set_target_properties(keepout_robot_cli PROPERTIES OUTPUT_NAME keepout-robot)
  target_include_directories(keepout_robot_cli PRIVATE src/cli src)
  target_link_libraries(keepout_robot_cli PRIVATE keepout_loop keepout_capture opencv_highgui opencv_imgcodecs CLI11::CLI11
                        nlohmann_json::nlohmann_json fmt::fmt)
  keepout_pch(keepout_robot_cli <CLI/CLI.hpp>)
  keepout_sanitized_front_end(keepout_robot_cli)
  keepout_unity(keepout_robot_cli 4)
  set(KEEPOUT_HAVE_OPENCV ON)
endif()

keepout_wanted(TESTS want_tests)
if(want_tests)
  find_package(GTest QUIET)
endif()
if(NOT KEEPOUT_BUILD_SSL)
  keepout_component(TESTS OFF "they need the SSL component (protobuf)")
else()
  keepout_component(TESTS "${GTest_FOUND}" "GoogleTest not found (apt-get install libgtest-dev libgmock-dev)")
endif()
enable_testing()
if(KEEPOUT_BUILD_TESTS)
include(GoogleTest)
add_executable(keepout_tests
  src/geom/geom_test.cc
  src/sim/sim_test.cc
  src/sim/plan_test.cc
  src/game/game_test.cc
  src/game/env_test.cc
  src/game/trial_test.cc
  src/learn/agents_test.cc
  src/learn/tiles_test.cc
  src/learn/learners_test.cc
  src/learn/learning_test.cc
  src/learn/cooperation_test.cc
  src/learn/deep_test.cc
  src/matrix/matrix_test.cc
  src/render/render_test.cc
  src/experiment/config_test.cc
  src/experiment/stats_test.cc
  src/experiment/session_log_test.cc
  src/experiment/replay_test.cc
  src/experiment/experiment_test.cc
  src/experiment/report_game_test.cc
  src/experiment/golden_test.cc
  src/cli/cli_test.cc
  src/cli/cli_experiment_test.cc
  src/cli/cli_render_test.cc
  src/cli/cli_robot_test.cc
  src/cli/hostile_test.cc
  src/robot/nxt_test.cc
  src/robot/robot_test.cc
  src/ssl/ssl_test.cc
  src/test_main.cc  # GoogleTest's main with a temporary folder a process (TEST_TMPDIR)
)
target_include_directories(keepout_tests PRIVATE src)
target_link_libraries(keepout_tests PRIVATE keepout keepout_render keepout_robot keepout_ssl nlohmann_json::nlohmann_json
                      GTest::gmock GTest::gtest)
target_compile_definitions(keepout_tests PRIVATE
  KEEPOUT_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  KEEPOUT_CLI="$<TARGET_FILE:keepout_cli>")
target_link_libraries(keepout_tests PRIVATE fmt::fmt SQLite::SQLite3 PNG::PNG ZLIB::ZLIB)
keepout_pch(keepout_tests <gtest/gtest.h> <gmock/gmock.h>)
keepout_test_files(keepout_tests)
keepout_unity(keepout_tests 8)
if(KEEPOUT_HAVE_SDL2)
  target_compile_definitions(keepout_tests PRIVATE KEEPOUT_HAVE_SDL2)
endif()
if(KEEPOUT_HAVE_OPENCV)
  target_sources(keepout_tests PRIVATE src/vision/vision_test.cc src/loop/loop_test.cc src/loop/loop_config_test.cc)
  target_compile_definitions(keepout_tests PRIVATE KEEPOUT_HAVE_OPENCV)
  target_link_libraries(keepout_tests PRIVATE keepout_loop)
  add_dependencies(keepout_tests keepout_robot_cli)
endif()
add_dependencies(keepout_tests keepout_cli)
gtest_discover_tests(keepout_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# heap allocations per decision, counted with a replaced operator new
add_executable(keepout_alloc_test src/learn/alloc_test.cc src/test_main.cc)
target_link_libraries(keepout_alloc_test PRIVATE keepout GTest::gmock GTest::gtest)
if(NOT KEEPOUT_SANITIZE)  # the sanitizers bring their own allocator
  gtest_discover_tests(keepout_alloc_test DISCOVERY_TIMEOUT 60)
endif()
endif()  # KEEPOUT_BUILD_TESTS

# the Python module (docs/PYTHON.md): pybind11 against the system's Python
# (/usr/bin/python3, or -DPython_EXECUTABLE=...), built into
# build/<preset>/python/keepout/ beside the package's Python files; pytest runs
# tests/python/ on it. Not under the sanitizers, whose runtimes the interpreter
# does not load.
keepout_wanted(PYTHON want_python)
if(want_python AND NOT KEEPOUT_SANITIZE)
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  set(PYBIND11_FINDPYTHON ON)
  find_package(Python COMPONENTS Interpreter Development.Module QUIET)
  find_package(pybind11 CONFIG QUIET)
  if(Python_FOUND)
    # numpy in the interpreter the module is built for: without it the module builds and cannot be imported
    execute_process(COMMAND ${Python_EXECUTABLE} -c "import numpy" RESULT_VARIABLE keepout_no_numpy
                    OUTPUT_QUIET ERROR_QUIET)
  endif()
endif()
if(KEEPOUT_SANITIZE)
  set(KEEPOUT_PYTHON AUTO)  # never in a sanitizer build, whatever was asked (or cached)
  keepout_component(PYTHON OFF "not in a sanitizer build")
elseif(NOT (Python_FOUND AND pybind11_FOUND))
  keepout_component(PYTHON OFF "pybind11 or Python's headers not found (apt-get install pybind11-dev python3-dev python3-numpy)")
else()
  if(keepout_no_numpy)
    keepout_component(PYTHON OFF "${Python_EXECUTABLE} has no numpy (apt-get install python3-numpy)")
  else()
    keepout_component(PYTHON ON "")
  endif()
endif()
if(KEEPOUT_BUILD_PYTHON)
  # the module links the library into a shared object; without semantic
  # interposition the calls inside it stay direct and inlinable, as in the executables
  foreach(lib ${KEEPOUT_CORE_MODULES} render)
    set(lib keepout_${lib})
    set_target_properties(${lib} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    target_compile_options(${lib} PRIVATE -fno-semantic-interposition)
  endforeach()
  pybind11_add_module(keepout_python MODULE NO_EXTRAS python/module.cc python/vector_env.cc python/agents.cc
                     python/experiment.cc)
  target_link_libraries(keepout_python PRIVATE keepout keepout_render)
  set_target_properties(keepout_python PROPERTIES OUTPUT_NAME _keepout
                        LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/keepout)
  # the package and its subpackages (keepout.deep)
  file(GLOB_RECURSE KEEPOUT_PY_FILES CONFIGURE_DEPENDS RELATIVE ${CMAKE_SOURCE_DIR}/python/keepout
       ${CMAKE_SOURCE_DIR}/python/keepout/*.py)
  foreach(name ${KEEPOUT_PY_FILES})
    configure_file(${CMAKE_SOURCE_DIR}/python/keepout/${name} ${CMAKE_BINARY_DIR}/python/keepout/${name} COPYONLY)
  endforeach()
  # the shipped game configs, inside the package: gymnasium.make's ids, one a
  # config (keepout/Attacker-nxt-v0, ...), find them wherever it is installed
  foreach(name nxt report ssl)
    configure_file(${CMAKE_SOURCE_DIR}/configs/${name}.toml ${CMAKE_BINARY_DIR}/python/keepout/configs/${name}.toml
                   COPYONLY)
  endforeach()
  # keepout.__version__ (the project's, as keepout --version prints it) and the
  # interpreter the module is built for, which the scripts run it with
  configure_file(${CMAKE_SOURCE_DIR}/python/_version.py.in ${CMAKE_BINARY_DIR}/python/keepout/_version.py @ONLY)
  configure_file(${CMAKE_SOURCE_DIR}/python/setup.py ${CMAKE_BINARY_DIR}/python/setup.py COPYONLY)
  if(KEEPOUT_BUILD_TESTS)
    add_test(NAME Python.pytest
             COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/python)
    # COST: the second longest test (about 45 s), started early so that it runs beside the rest
    set_tests_properties(Python.pytest PROPERTIES TIMEOUT 600 COST 5000 ENVIRONMENT
      "PYTHONPATH=${CMAKE_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1;KEEPOUT_CLI=$<TARGET_FILE:keepout_cli>")
    add_dependencies(keepout_tests keepout_python)
  endif()
endif()

# the README's tour, top to bottom as written, in a fresh clone of this
# checkout's HEAD with this build linked in (scripts/tour.sh); it needs every
# front end, so only where all are built
find_program(GIT_EXECUTABLE git)
if(NOT KEEPOUT_SANITIZE AND GIT_EXECUTABLE AND TARGET keepout_python AND TARGET keepout_robot_cli
   AND KEEPOUT_BUILD_TESTS)
  add_test(NAME Tour.ReadmeRunsTopToBottom COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/tour.sh --clone ${CMAKE_BINARY_DIR})
  # the longest test: started first, so that the others run beside it
  set_tests_properties(Tour.ReadmeRunsTopToBottom PROPERTIES TIMEOUT 900 COST 10000 LABELS slow)
endif()

# the installed package as its users use it: cmake --install into a fresh
# prefix, examples/cpp built against it (find_package and pkg-config), the
# relocatable tarball run from elsewhere (scripts/install-test.sh; the headless
# build's own run, with its ldd check, is make test-headless)
if(KEEPOUT_BUILD_TESTS AND NOT KEEPOUT_SANITIZE)
  add_test(NAME Install.PackageBuildsADownstreamProjectAndRunsFromAnyFolder
           COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/install-test.sh ${CMAKE_BINARY_DIR})
  set_tests_properties(Install.PackageBuildsADownstreamProjectAndRunsFromAnyFolder PROPERTIES TIMEOUT 600 COST 3000)
endif()

# scripts/setup.sh when it cannot install: what each component lacks
if(KEEPOUT_BUILD_TESTS AND NOT KEEPOUT_SANITIZE)
  add_test(NAME Setup.SaysWhatEachComponentLacksWhenItCannotInstall
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/scripts/setup_test.sh)
endif()

# micro-benchmarks (Google Benchmark); not part of the tests, built with them
if(KEEPOUT_BUILD_TESTS)
  find_package(benchmark QUIET)
endif()
if(benchmark_FOUND)
  add_executable(keepout_bench bench/micro.cc)
  target_link_libraries(keepout_bench PRIVATE keepout benchmark::benchmark)
endif()

# --- installing (docs/INSTALL.md) ---------------------------------------------
# cmake --install BUILD --prefix P: the public headers, the libraries, keepout
# and keepout-robot, the configs and docs, a CMake package (find_package(keepout
# CONFIG): keepout::keepout, keepout::render, keepout::robot, keepout::ssl,
# keepout::vision, keepout::loop) and a pkg-config
# file; the Python package under P/lib/python3/dist-packages (Debian's place
# for the system's Python; KEEPOUT_INSTALL_PYTHONDIR). cpack makes a .deb and
# a relocatable .tar.gz of the same.
set(KEEPOUT_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/keepout)
set(KEEPOUT_INSTALL_PYTHONDIR lib/python3/dist-packages CACHE STRING "where cmake --install puts the Python package")
# keepout experiment --agent runs Python's keepout.experiment: in the interpreter the module is built for
if(KEEPOUT_BUILD_PYTHON)
  set(keepout_cli_python "${Python_EXECUTABLE}")
else()
  set(keepout_cli_python "")
endif()
target_compile_definitions(keepout_cli PRIVATE KEEPOUT_PYTHON_EXECUTABLE="${keepout_cli_python}"
                           KEEPOUT_INSTALL_PYTHONDIR="${KEEPOUT_INSTALL_PYTHONDIR}")
set_target_properties(keepout PROPERTIES EXPORT_NAME keepout)
set(keepout_headers_core agents checkpoint config deep env env_pool experiment features files game geom json_brief
    learn learner match matrix names nxt nxt_json observation plan render replay rig_fit robot runner session_log
    sim stats store tiles)
list(TRANSFORM keepout_headers_core PREPEND include/keepout/)
list(TRANSFORM keepout_headers_core APPEND .h)
install(FILES ${keepout_headers_core} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/keepout COMPONENT dev)
set_target_properties(keepout_render PROPERTIES EXPORT_NAME render)
set_target_properties(keepout_robot PROPERTIES EXPORT_NAME robot)
set(keepout_core_targets ${KEEPOUT_CORE_MODULES})
list(TRANSFORM keepout_core_targets PREPEND keepout_)
install(TARGETS keepout ${keepout_core_targets} keepout_render keepout_robot EXPORT keepoutTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
set(KEEPOUT_PACKAGE_COMPONENTS "")
if(KEEPOUT_BUILD_SSL)
  set_target_properties(keepout_ssl PROPERTIES EXPORT_NAME ssl)
  install(FILES include/keepout/ssl.h include/keepout/ssl_json.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/keepout COMPONENT dev)
  install(TARGETS keepout_ssl EXPORT keepoutTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  list(APPEND KEEPOUT_PACKAGE_COMPONENTS ssl)
endif()
if(KEEPOUT_BUILD_ROBOTS)
  set_target_properties(keepout_vision PROPERTIES EXPORT_NAME vision)
  install(FILES include/keepout/vision.h include/keepout/robot_loop.h
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/keepout COMPONENT dev)
  install(TARGETS keepout_vision keepout_loop EXPORT keepoutTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          COMPONENT dev
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(TARGETS keepout_robot_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  list(APPEND KEEPOUT_PACKAGE_COMPONENTS robots)
endif()
install(TARGETS keepout_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY configs/ DESTINATION ${CMAKE_INSTALL_DATADIR}/keepout/configs)
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} PATTERN img EXCLUDE)
install(DIRECTORY examples/cpp DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples)
if(KEEPOUT_BUILD_PYTHON)
  install(DIRECTORY ${CMAKE_BINARY_DIR}/python/keepout DESTINATION ${KEEPOUT_INSTALL_PYTHONDIR}
          PATTERN __pycache__ EXCLUDE)
endif()

include(CMakePackageConfigHelpers)
install(EXPORT keepoutTargets NAMESPACE keepout:: DESTINATION ${KEEPOUT_INSTALL_CMAKEDIR} COMPONENT dev)
configure_package_config_file(cmake/keepoutConfig.cmake.in ${CMAKE_BINARY_DIR}/keepoutConfig.cmake
                              INSTALL_DESTINATION ${KEEPOUT_INSTALL_CMAKEDIR})
# 0.x: a minor version may change the API, so only the same 0.MINOR matches
write_basic_package_version_file(${CMAKE_BINARY_DIR}/keepoutConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/keepoutConfig.cmake ${CMAKE_BINARY_DIR}/keepoutConfigVersion.cmake
        DESTINATION ${KEEPOUT_INSTALL_CMAKEDIR} COMPONENT dev)
# pkg-config: the library is static, so what it links with is in Requires and
# Libs; the prefix is found from the file's own place (relocatable)
string(REGEX REPLACE "[^/]+" ".." KEEPOUT_PC_UP "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
set(KEEPOUT_PC_LIBS "")
if(BLUETOOTH_LIBRARY AND want_robots)
  set(KEEPOUT_PC_LIBS "-lbluetooth")
endif()
configure_file(cmake/keepout.pc.in ${CMAKE_BINARY_DIR}/keepout.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/keepout.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT dev)

# cpack: keepout_VERSION_ARCH.deb (its dependencies from dpkg-shlibdeps, and
# the Python module's) and keepout-VERSION-Linux.tar.gz, relocatable
set(CPACK_PACKAGE_NAME keepout)
set(CPACK_PACKAGE_VENDOR "keepout")
set(CPACK_PACKAGE_CONTACT "keepout developers <keepout@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "multi-agent reinforcement learning in the robot game Keepout (GraWoLF)")
set(CPACK_PACKAGE_DESCRIPTION "The Keepout simulator, GraWoLF, PG and SARSA(lambda) learners, experiments with a\n"
    " results store, rendering, the robot loop and a Python module (docs/INSTALL.md).")
set(CPACK_RESOURCE_FILE_README ${CMAKE_SOURCE_DIR}/README.md)
set(CPACK_GENERATOR "DEB;TGZ")
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(keepout_deb_depends "fonts-dejavu-core")
if(KEEPOUT_BUILD_PYTHON)
  # the module is built for one minor version of CPython
  math(EXPR keepout_py_next "${Python_VERSION_MINOR} + 1")
  string(APPEND keepout_deb_depends ", python3 (>= ${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}), "
         "python3 (<< ${Python_VERSION_MAJOR}.${keepout_py_next}), python3-numpy")
endif()
set(CPACK_DEBIAN_PACKAGE_DEPENDS "${keepout_deb_depends}")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "python3-matplotlib, python3-tk, ffmpeg")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "python3-torch")
include(CPack)

get_property(keepout_summary GLOBAL PROPERTY KEEPOUT_SUMMARY)
list(JOIN keepout_summary "\n" keepout_summary)
message(STATUS "keepout ${PROJECT_VERSION}: core built; the components:\n${keepout_summary}")
