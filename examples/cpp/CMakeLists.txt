# A project of its own that uses an installed keepout: find_package finds the
# library and what it links with (docs/INSTALL.md). Built against the install
# prefix by the tests (scripts/install-test.sh).
cmake_minimum_required(VERSION 3.25)
project(keepout_example LANGUAGES CXX)

find_package(keepout 0.1 CONFIG REQUIRED)
add_executable(keepout_example play.cc)
target_link_libraries(keepout_example PRIVATE keepout::keepout)
