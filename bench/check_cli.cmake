# Checks one bench binary's command line (run by CTest, see bench/CMakeLists.txt):
#   cmake -DBIN=path/to/bench_x -DNAME=bench_x [-DBAD="--size 0|mode-x"] -P check_cli.cmake
# --help prints the usage and exits 0 without measuring anything or printing JSON; an unknown
# option or a bad value (--reps 0, -3 or nan, and each |-separated line of BAD) exits 1 with
# one line "NAME: error: ..." on stderr and nothing on stdout.
if(NOT BIN OR NOT NAME)
  message(FATAL_ERROR "check_cli.cmake: BIN and NAME are required")
endif()
set(failures "")

execute_process(COMMAND "${BIN}" --help RESULT_VARIABLE rc OUTPUT_VARIABLE out
                ERROR_VARIABLE err TIMEOUT 20)
string(STRIP "${out}" stripped)
if(NOT rc STREQUAL "0")
  string(APPEND failures "\n  --help: exit status ${rc} (expected 0); stderr: ${err}")
elseif(stripped MATCHES "^[{]")
  string(APPEND failures "\n  --help: stdout starts with '{' (JSON instead of the usage)")
elseif(NOT stripped MATCHES "Usage: ")
  string(APPEND failures "\n  --help: no usage on stdout: ${out}")
endif()

set(cases "--reps 0" "--reps -3" "--reps nan" "--reps" "--no-such-option")
if(BAD)
  string(REPLACE "|" ";" extra "${BAD}")
  list(APPEND cases ${extra})
endif()
foreach(args IN LISTS cases)
  separate_arguments(argv UNIX_COMMAND "${args}")
  execute_process(COMMAND "${BIN}" ${argv} RESULT_VARIABLE rc OUTPUT_VARIABLE out
                  ERROR_VARIABLE err TIMEOUT 20)
  string(REGEX REPLACE "\n$" "" line "${err}")
  if(NOT rc STREQUAL "1")
    string(APPEND failures "\n  ${args}: exit status ${rc} (expected 1); stderr: ${err}")
  elseif(NOT out STREQUAL "")
    string(APPEND failures "\n  ${args}: printed on stdout: ${out}")
  elseif(line MATCHES "\n" OR NOT line MATCHES "^${NAME}: error: ")
    string(APPEND failures "\n  ${args}: expected one line '${NAME}: error: ...' on stderr, "
                           "got: ${err}")
  endif()
endforeach()

if(failures)
  message(FATAL_ERROR "${NAME}:${failures}")
endif()
list(LENGTH cases n)
message(STATUS "${NAME}: --help and ${n} bad command lines behave")
