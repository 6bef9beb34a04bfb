# The slowest tests start first (ctest -j starts the highest COST first). ctest learns the costs in
# Testing/Temporary/CTestCostData.txt after a run, but a fresh clone (CI) has none and ran the
# tests in their number order: LabServerTest.FullTeachingFlowOverRestAndWebSocket (174 s under
# ASan, 12 s in dev) started 440th of 448 and ran ~150 s alone on one of the two cores.
# Included by ctest after the discovered tests (tests/CMakeLists.txt, TEST_INCLUDE_FILES); a name
# a preset does not have is ignored. Costs: seconds under ASan+UBSan at 6868480 (dev-only tests:
# their dev seconds); only the order matters.
foreach(entry
    LabServerTest.FullTeachingFlowOverRestAndWebSocket=174
    TeachingParity.ASessionAnnouncesWhatTheCalibrationExperimentMeasuredForItsRun0=67
    ImitationShort.TheBodyModelRaisesTheSuccessRate=61
    TeachingRun.ItsStepsReportEnoughToRebuildItExactly=69
    ExperimentShardTest.CalibrationOnWorldsMergeIsByteIdentical=54
    ExperimentShardTest.ImitationMergeIsByteIdentical=46
    LabServerTest.RestartRestoresEveryModelFromSnapshotAndReplay=42
    ExperimentShardTest.CalibrationMergeIsByteIdentical=42
    ExperimentShardTest.ProgressMergeIsByteIdentical=42
    ExperimentRunner.EveryExperimentRunsFromItsRequest=37
    ExperimentShardTest.StrategiesMergeIsByteIdentical=31
    LabHardening.StopEndsAnExplorationThatHearsNothingWithinAFractionOfASecond=25
    LabHardening.AnEvaluationIsComputedOffTheIoThreads=24
    LabCrash.KillNineDuringExplorationLosesNoAcknowledgedSample=24
    ExperimentCliTest.CalibrationOnASetOfWorldsReportsEachAndThePool=23
    ExperimentShardTest.BodyMergeIsByteIdentical=20
    Progress.ReportsCurvesDerivativesCorrelationAndIsDeterministic=19
    Experiments.ShortStrategiesPriorLearnsFasterThanRandom=19
    ExperimentShardTest.SnapshotsMergeIsByteIdentical=18
    ExperimentShardTest.MoreShardsThanRunsLeaveEmptyShardsThatMerge=18
    LabHardening.GoalSamplesAreDrawnOffTheIoThreads=17
    Experiments.EveryGoalIsHeardWhereTheHardRuleLeftOneUnheard=16
    ExperimentShardTest.BadShardsGiveOneErrorLineAndExitCode2=15
    Imitation.AttemptsArePairwiseGoalsWithEstimates=13
    LabHardening.ADemonstrationRunsOnTheWorkerWhileHealthAnswers=13
    SoundSeparation.NearestCentroidSeparatesEverySoundForEachTimbre=13)
  string(REPLACE "=" ";" entry "${entry}")
  list(GET entry 0 name)
  list(GET entry 1 cost)
  set_tests_properties("${name}" PROPERTIES COST "${cost}")
endforeach()
