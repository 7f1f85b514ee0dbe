// The command table (commands.h): every command of reachcast once, in the order the help lists
// them, with its description, whether it runs networks and the function that declares it.
// Compiled into each executable: in reachcast (REACHCAST_NETWORKS 0) the network commands
// have no add function; reachcast lists them and execs reachcast-nn, which has them all.
#include "commands.h"

#if REACHCAST_NETWORKS
#define NETWORK(add) &add
#else
#define NETWORK(add) nullptr
#endif

namespace reachcast::app {

const Command kCommands[] = {
    {"simulate", "run the virtual study: bags + annotations.csv + study.json", false, AddSimulateCommand},
    {"bag-info", "topics, message counts and rates of a recording (from its summary and index)", false,
     AddBagInfoCommand},
    {"check",
     "reads every record of a recording (lengths, chunk CRCs and sizes, the index); exits 2 naming the first bad "
     "byte offset",
     false, AddCheckCommand},
    {"convert", "convert recordings between ROS 1 bags and ROS 2 rosbag2 MCAP, keeping stamps and payload bytes", false,
     AddConvertCommand},
    {"extract", "recordings + annotations -> dataset cache (features per motion)", false, AddExtractCommand},
    {"annotate",
     "fills the empty onset_s and end_s of a session's annotation file from its wrist IMU, marked detected "
     "for review; a person's values are kept",
     false, AddAnnotateCommand},
    {"onsets", "online onset detection from the IMU, measured against the annotations", false, AddOnsetsCommand},
    {"analyze", "reaching-time statistics, ANOVA, Tukey HSD and SAD motion images", false, AddAnalyzeCommand},
    {"import", "plain files of already-segmented motions (any shelf, any sensors) -> dataset", false, AddImportCommand},
    {"report", "one self-contained HTML page of the analysis and the evaluation", false, AddReportCommand},
    {"demo", "the main job, end to end, on a small simulated study", true, NETWORK(AddDemoCommand)},
    {"calibrate",
     "the simulator against the paper: a study at the paper's scale, Table 1, and every model on the paper's "
     "protocol beside Table 3 (OUT/calibration.md)",
     true, NETWORK(AddCalibrateCommand)},
    {"model", "the networks", true, NETWORK(AddModelCommand)},
    {"train", "cross-validation on the training split, then the test split (the paper's protocol)", true,
     NETWORK(AddTrainCommand)},
    {"evaluate", "a trained run on a dataset's split: predictions.csv and metrics.json", true,
     NETWORK(AddEvaluateCommand)},
    {"compare",
     "the paper's comparison: unimodal baselines and the fusion model, same protocol, beside gradient-boosted trees",
     true, NETWORK(AddCompareCommand)},
    {"baseline", "the classical peer: gradient-boosted trees (XGBoost) on the same windows, folds and metrics", true,
     NETWORK(AddBaselineCommand)},
    {"early",
     "early-prediction curves of a trained run on the test split: accuracy against observed time and fraction of "
     "the motion, confidence stopping",
     true, NETWORK(AddEarlyCommand)},
    {"replay", "recorded bags through the streaming predictor: decisions, latency, grace time per motion", true,
     NETWORK(AddReplayCommand)},
    {"node",
     "the live ROS node: subscribes to the recording topics, publishes decisions (docs/realtime.md). ROS 1: "
     "parameters as private parameters, e.g. _model:=RUN _window:=0.5; ROS 2 (DDS, no ROS 2 installation "
     "needed): --ros-args -p model:=RUN -p window:=0.5",
     true, NETWORK(AddNodeCommand)},
    {"play", "plays a ROS 1 bag or rosbag2 recording onto ROS 2's wire with its timing, as ros2 bag play does", true,
     NETWORK(AddPlayCommand)},
    {"record", "records the ROS 2 node's outputs (and any topics listed) into a rosbag2 MCAP folder", true,
     NETWORK(AddRecordCommand)},
    {"protocol",
     "run the study's seeded schedule for a real participant: full-screen countdown and target, cues published on "
     "/experiment/cue (space: pause/resume, q or Esc: abort)",
     true, NETWORK(AddProtocolCommand)},
    {"facemesh", "MediaPipe's 468 face landmarks from a colour image, on MediaPipe's own models (docs/facemesh.md)",
     true, NETWORK(AddFacemeshCommand)},
    {"completion",
     "a bash completion script of every command and flag: source <(reachcast completion bash) (run by reachcast-nn, "
     "which knows every command's flags)",
     true, NETWORK(AddCompletionCommand)},
};
const int kCommandCount = static_cast<int>(sizeof(kCommands) / sizeof(kCommands[0]));

}  // namespace reachcast::app
