// A valid dataset manifest and normalisation file of one motion: the dataset fuzz target's
// fixed half and its seeds.
#pragma once

namespace reachcast::fuzz {

inline const char* kDatasetJson =
    R"({"format":"reachcast-dataset","format_version":1,"created_by":"fuzz","classes":["a","b"],
"window":"0.5s","split_seed":1,"feature_sizes":{"face":4,"imu":3,"depth":5},"imu_channels":2,
"rates_hz":{"camera":15,"imu":100},"depth_image":{"width":2,"height":2},
"files":{"face":"face.f32","imu":"imu.f32","depth":"depth.f32","normalization":"normalization.json"},
"motions":[{"id":"m1","participant":1,"set":1,"trial":1,"label":0,"class":"a","source":"x","split":"train",
"cue":"1.0","onset":"1.5","onset_source":"annotated","annotated_onset":"1.5","end":"2.5","duration_s":1.0,
"window_s":0.5,"window_begin":"1.5","window_end":"2.0","face":{"present":true,"offset":0,"rows":1,"missing":0},
"imu":{"present":true,"offset":0,"rows":2,"missing":0},"depth":{"present":false,"offset":0,"rows":0,"missing":0},
"depth_crop":[0,0,2,2]}]})";
inline const char* kNormalizationJson =
    R"({"computed_on":"train split only","motions":1,"imu_mean":[0,0],"imu_sd":[1,1],
"face_mean_xyz":[0,0,0],"face_sd_xyz":[1,1,1],"depth_mean_m":1,"depth_sd_m":1})";

}  // namespace reachcast::fuzz
