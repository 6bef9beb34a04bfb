# The slowest tests start first (ctest -j starts the highest COST first). ctest learns the costs in
# Testing/Temporary/CTestCostData.txt after a run, but a fresh clone (CI) has none and ran the
# tests in their number order: LabServerTest.FullTeachingFlowOverRestAndWebSocket (174 s under
# ASan, 12 s in dev) started 440th of 448 and ran ~150 s alone on one of the two cores.
# Only the few longest get a cost: every test with a cost starts before all those without, so
# listing the next ones (the shard merges, Restart…, EveryExperiment…, which run several
# processes or threads) made them all run beside FullTeachingFlow and starved it: on this machine
# under load its body job overran the test's 120 s wait. The others keep their number order.
# Included by ctest after the discovered tests (tests/CMakeLists.txt, TEST_INCLUDE_FILES); a name
# a preset does not have is ignored. Costs: seconds under ASan+UBSan at 6868480 (dev-only tests:
# their dev seconds); only the order matters.
foreach(entry
    LabServerTest.FullTeachingFlowOverRestAndWebSocket=174
    TeachingParity.ASessionAnnouncesWhatTheCalibrationExperimentMeasuredForItsRun0=67
    ImitationShort.TheBodyModelRaisesTheSuccessRate=61)
  string(REPLACE "=" ";" entry "${entry}")
  list(GET entry 0 name)
  list(GET entry 1 cost)
  set_tests_properties("${name}" PROPERTIES COST "${cost}")
endforeach()
