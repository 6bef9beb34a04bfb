#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (the README's second quick-start command
# and what CI runs):
#   dev        warnings as errors; the whole suite (engine, sim, lab, server incl. crash and load)
#   asan-ubsan the test binaries (no benchmarks) and the suite under ASan/UBSan, but for the tests
#              whose paths other tests already run under the sanitizers (see below); the load
#              tests last, alone and shorter. Its build runs at low priority during the dev
#              tests (when both stages are listed).
#   asan-ubsan-full (not in the default list) the whole suite under ASan/UBSan, the tests left
#              out above included, then the load tests alone at full length (10-15 min more
#              test time)
#   tsan       the server's concurrency tests under ThreadSanitizer (their binary only)
#   web        the browser lab: unit tests, Dockerfile check, end-to-end in Debian's chromium
#   fuzz       the libFuzzer harnesses of tests/fuzz (clang), a short run of each from the kept
#              corpus (NOTEREACH_FUZZ_SECONDS, default 20 s each, two at a time)
# NOTEREACH_TEST_PRESETS="dev web" runs a subset, NOTEREACH_TEST_PRESETS=asan-ubsan-full the
# sanitizer stage without its exclusions.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
presets=(dev asan-ubsan tsan web fuzz)
[[ -n "${NOTEREACH_TEST_PRESETS:-}" ]] && read -r -a presets <<<"$NOTEREACH_TEST_PRESETS"
start=$SECONDS
# What the sanitizer stage builds: the test binaries (no benchmarks) and the binary the server
# tests run (NOTEREACH_BINARY: experiments as child processes, the CLI tests, LabCrash).
asan_targets=(engine_tests sim_tests lab_tests server_tests notereach)
# Free disk where the builds go, said before each stage: a CI run at b04c912 stopped with "No
# space left on device" in the dev build. A fresh clone's whole run used 4.2 GB at its peak
# (d404501: the ASan tree 2.3 GB, TSan 1.0, fuzz 0.4, dev 0.35; README, "Development").
free_gb() { df -Pk . | awk 'NR == 2 { printf "%.1f", $4 / 1048576 }'; }
if awk -v f="$(free_gb)" 'BEGIN { exit !(f < 5) }'; then
  echo "test.sh: warning: only $(free_gb) GB free here; the builds and tests need about 4.5" >&2
fi
for preset in "${presets[@]}"; do
  echo "== $preset (at $((SECONDS - start)) s, $(free_gb) GB free)" >&2
  case "$preset" in
    dev)
      bash scripts/build.sh dev
      # The sanitizer stage's build, at low priority on what the dev tests leave idle: they use
      # 355 core-seconds (user+sys of ctest, 0a59396) of the 634 their 317 s on two cores offer
      # (many are real-time or wait on child processes: the load tests, Deploy.SlurmSweep run
      # alone, LabCrash, the stop tests), and the build needs ~890. At nice 15 a test that wants a
      # core gets it (all 463 passed so, twice, on a machine shared with another build); the
      # sanitizer stage waits for the rest of the build, then only runs. Both jobs, as for the
      # fuzz build below.
      if [[ " ${presets[*]} " == *" asan-ubsan"* && -z "${asan_done:-}" ]]; then
        (cmake --preset asan-ubsan >/dev/null &&
          nice -n 15 cmake --build --preset asan-ubsan -j "${NOTEREACH_JOBS:-$(nproc)}" --target "${asan_targets[@]}") \
          >build/asan-prebuild.log 2>&1 &
        asan_prebuild=$!
      fi
      ctest --preset dev --output-on-failure ;;
    asan-ubsan|asan-ubsan-full)
      if [[ -n "${asan_prebuild:-}" ]]; then
        wait "$asan_prebuild" || { cat build/asan-prebuild.log >&2; echo "asan-ubsan: the background build failed" >&2; exit 1; }
        asan_prebuild=""
        echo "asan-ubsan: built in the background during the dev tests (build/asan-prebuild.log)" >&2
      else
        cmake --preset asan-ubsan >/dev/null
        cmake --build --preset asan-ubsan -j "${NOTEREACH_JOBS:-$(nproc)}" --target "${asan_targets[@]}"
      fi
      asan_done=1
      # No tsan build beside these tests: at 5ff23ca, with one at nice 15 here, FullTeachingFlow
      # (189 s alone under ASan) hit ctest's 600 s timeout in a fresh-clone run.
      if [[ "$preset" == asan-ubsan-full ]]; then
        ctest --preset asan-ubsan --output-on-failure -E 'LabLoad'
        ctest --preset asan-ubsan --output-on-failure -j 1 -R 'LabLoad'
        continue
      fi
      # Left to the dev stage (and to asan-ubsan-full), since their code runs under the sanitizers
      # in other tests and here they would only repeat it (3.6 of this stage's 19 min of test CPU
      # time at 6bf5bbc):
      # ImitationShort (a minute in the dev build, ten here); LabCrash (kill -9 cycles: a killed
      # child reports nothing; restoring is LabServerTest.Restart*); HealthStaysFast (8 real-time
      # clients on the paths of FullTeachingFlow and the evaluation and draw tests); determinism
      # over thread counts (the same runs twice); SoundSeparation on two more data sets;
      # TeachingParity (a session and an experiment through the same TeachingRun steps, which
      # TeachingRun.* and FullTeachingFlow run here); Deploy.SlurmSweep (76 s of experiments in
      # the dev build, several minutes here; its server code runs here in SlurmBackendTest.*).
      # And (4.5 min of this stage's test time at 6868480, half a minute in the dev build):
      # four of the seven ExperimentShardTest.*MergeIsByteIdentical: the shard writer, the merge
      # and the run codecs run here in Snapshots-, Body- and CalibrationOnWorldsMerge… (that one
      # also the world set's flattened run index), the strategies' shards in BadShards… and
      # AShardWrites…; Strategies- repeats those, Progress- is the progress codec
      # (RunResultsCodec.Progress* here) and writer (ExperimentCurvesTest.Progress* here),
      # Imitation- and Calibration- are CalibrationOnWorlds-'s runs and writer on one world (the
      # imitation view of that writer: ExperimentRunner.EveryExperimentRunsFromItsRequest here);
      # ExperimentShardTest.MoreShardsThanRunsLeaveEmptyShardsThatMerge (empty shards are merged
      # here by the N = 3 and 4 merges of the three kept above);
      # TeachingRun.ItsStepsReportEnoughToRebuildItExactly (69 s here: the journal's Restore*/
      # Add* steps run here in LabServerTest.RestartRestoresEveryModelFromSnapshotAndReplay, its
      # Demonstrate/Explore/Practise in FullTeachingFlow and TeachingRun.SameOptions…);
      # ExperimentCliTest.CalibrationOnASetOfWorlds… (the same two-world set, run whole and
      # reported, in ExperimentShardTest.CalibrationOnWorldsMerge…).
      # And (37 s of this stage's test time at b14d017, 8 s in the dev build):
      # Progress.ReportsCurvesDerivativesCorrelationAndIsDeterministic (RunProgressReports on two
      # threads, then again on one: the same runs, curves, derivatives, correlations and plateaus
      # run here through the CLI in ExperimentCurvesTest.ProgressWritesCurvesCorrelationsAndReport,
      # and determinism over thread counts is left to dev as above);
      # Experiments.ShortStrategiesPriorLearnsFasterThanRandom (a learning outcome, prior above
      # random over 4 runs of 60 samples: RunStrategies with those two strategies runs here in
      # ExperimentCliTest.StrategiesWritesCsvSummaryAndReport and the shard tests, a prior run of
      # 80 samples and 100 candidates through the same OneRun in
      # Exploration.ActiveLearningRaisesPrecisionOverTheRun, 60 and 60 in FullTeachingFlow).
      ctest --preset asan-ubsan --output-on-failure \
        -E 'LabLoad|ImitationShort|LabCrash|HealthStaysFast|IndependentOfThreadCount|DeterministicWhateverTheThreadCount|SoundSeparation.BothTimbresMixed|SoundSeparation.MultimodalHalves|TeachingParity|Deploy.SlurmSweep|ExperimentShardTest.(Strategies|Progress|Imitation|Calibration)MergeIsByteIdentical|ExperimentShardTest.MoreShardsThanRuns|TeachingRun.ItsStepsReportEnoughToRebuildItExactly|ExperimentCliTest.CalibrationOnASetOfWorlds|Progress.ReportsCurvesDerivativesCorrelationAndIsDeterministic|Experiments.ShortStrategiesPriorLearnsFasterThanRandom'
      # The load tests alone (no other test competing for the cores), shorter: 5 s of wrk, 15 s of 100 followers of a real-time session.
      NOTEREACH_LOAD_WRK_S=5 NOTEREACH_LOAD_WS_S=15 ctest --preset asan-ubsan --output-on-failure -j 1 -R 'LabLoad' ;;
    tsan)
      cmake --preset tsan >/dev/null
      cmake --build --preset tsan -j "${NOTEREACH_JOBS:-$(nproc)}" --target server_concurrency_tests
      # The fuzz stage's build, at low priority on what the TSan tests and the web stage leave
      # idle (mostly one thread's work): the fuzz stage waits for it, then only runs. Both jobs:
      # at nice 15 it takes what is idle, and the rest runs at full speed once nothing competes
      # (one job left half the machine idle while the fuzz stage waited, 157 s at b14d017).
      if [[ " ${presets[*]} " == *" fuzz "* ]]; then
        read -r -a fuzz_build_targets <<<"${NOTEREACH_FUZZ_TARGETS:-wav layout model http ws}"
        (cmake --preset fuzz >/dev/null &&
          nice -n 15 cmake --build --preset fuzz -j "${NOTEREACH_JOBS:-$(nproc)}" --target "${fuzz_build_targets[@]/#/fuzz_}") \
          >build/fuzz-prebuild.log 2>&1 &
        fuzz_prebuild=$!
      fi
      # FullTeachingFlow is 9/10 of these tests' time under TSan (~125 of 140 s, mostly one
      # thread's work): it runs in a process of its own beside the others, its output after theirs.
      export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1"
      tsan_tests=build/tsan/tests/server_concurrency_tests flow_log=build/tsan/full-teaching-flow.log
      "$tsan_tests" --gtest_filter='LabServerTest.FullTeachingFlow*' >"$flow_log" 2>&1 &
      flow=$!
      flow_rc=0 others_rc=0
      "$tsan_tests" --gtest_filter='*Concurren*:StoreConcurrencyTest.*:NetWebSocketTest.*:NetServerTest.*:LabServerTest.ConflictsAreReportedNotQueued:ExperimentRunner.CancelKillsARunningChild-LabServerTest.FullTeachingFlow*' || others_rc=$?
      wait "$flow" || flow_rc=$?
      cat "$flow_log"
      unset TSAN_OPTIONS
      ((others_rc == 0 && flow_rc == 0)) || { echo "tsan: tests failed (exit $others_rc, FullTeachingFlow $flow_rc)" >&2; exit 1; } ;;
    web)
      [[ -x build/dev/server/notereach ]] || bash scripts/build.sh dev
      bash scripts/test-web.sh build/dev/server/notereach ;;
    fuzz)
      if [[ -n "${fuzz_prebuild:-}" ]]; then
        wait "$fuzz_prebuild" || { cat build/fuzz-prebuild.log >&2; echo "fuzz: the background build failed" >&2; exit 1; }
        echo "fuzz: built in the background during tsan/web (build/fuzz-prebuild.log)" >&2
      fi
      # NOTEREACH_FUZZ_TARGETS="wav layout model" skips the lab server's harnesses (and their build).
      read -r -a fuzz_targets <<<"${NOTEREACH_FUZZ_TARGETS:-wav layout model http ws}"
      NOTEREACH_FUZZ_JOBS=2 bash scripts/fuzz.sh "${NOTEREACH_FUZZ_SECONDS:-20}" "${fuzz_targets[@]}" ;;
    *) echo "test.sh: unknown preset '$preset'" >&2; exit 2 ;;
  esac
done
echo "== all tests passed in $((SECONDS - start)) s" >&2
