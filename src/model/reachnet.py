# reachcast's network, defined once (docs/study.md §7; the choices in docs/model.md).
#
# TorchScript source: the methods of one module whose parameters, buffers and attributes
# src/model/networks.cpp registers (names as `face_lstm_weight_ih_l0`: the branch, the
# layer, the tensor). LibTorch compiles it (torch::jit::Module::define) when a network is
# made; training runs it through autograd, the trained module is the deployment artefact
# as it is, Python's torch.jit.load runs it without our code, and the streaming predictor
# calls its pieces (docs/realtime.md). Nothing else defines the network.
#
# Three directives, read by src/model/definition.cpp before compiling (each on a line of
# its own; to Python they are comments):
#   #if FLAG / #if not FLAG ... #endif   the lines between only when the configuration has
#                                        (has not) FLAG: face, imu, depth, face_relative,
#                                        face_per_frame, depth_relative;
#   #for B in sequence_branches ... #end the lines between once per sequence branch of the
#                                        configuration (face, imu), with {B} its name;
#   #for L in classifier_hidden ... #end once per hidden classifier layer, {L} its index
#                                        in the Sequential it was (0, 3, 6, ...);
# and {classifier_out}, the output layer's index. Every number the arithmetic needs is an
# attribute or a tensor's size, so the text is the same for every configuration.
#
# Inputs are the window rows as the dataset stores them ([B, T, features], elapsed time
# last); an absent modality's argument is ignored and may be an empty tensor.

# One direction of a one-layer LSTM over rows x [B, T, F] from state (h, c), each
# [1, B, hidden]: (outputs [B, T, hidden], h, c). Resumable, so the streaming predictor
# runs the forward direction as rows arrive.
def lstm_direction(self, x, h, c, w_ih, w_hh, b_ih, b_hh):
    out = torch.lstm(x, [h, c], [w_ih, w_hh, b_ih, b_hh], True, 1, 0.0, self.training, False, True)
    return out[0], out[1], out[2]

# Multi-head self-attention over the two directions' outputs fwd and rev ([B, T, H] each),
# as torch.nn.MultiheadAttention computes it: [T, B, 2H]. Keys where `valid` [B, T] is
# false are left out (a window shorter than the batch's longest).
def attention(self, fwd, rev, valid, w_in, b_in, w_out, b_out, heads: int, scale: float):
    b = fwd.size(0)
    t = fwd.size(1)
    e = 2 * fwd.size(2)
    hd = e // heads
    seq = torch.cat([fwd, rev], 2).transpose(0, 1)
    qkv = torch.linear(seq, w_in, b_in)
    q = qkv.narrow(2, 0, e).contiguous().view([t, b * heads, hd]).transpose(0, 1)
    k = qkv.narrow(2, e, e).contiguous().view([t, b * heads, hd]).transpose(0, 1)
    v = qkv.narrow(2, 2 * e, e).contiguous().view([t, b * heads, hd]).transpose(0, 1)
    scores = torch.bmm(q * scale, k.transpose(1, 2))
    keys = valid.logical_not().repeat_interleave(heads, 0).unsqueeze(1)
    w = torch.softmax(scores.masked_fill(keys, float('-inf')), -1)
    a = torch.bmm(w, v).transpose(0, 1).contiguous().view([t, b, e])
    return torch.linear(a, w_out, b_out)

# Each window's valid rows [B, T] (lengths [B]: rows each window holds) and the index that
# reverses each window's own rows in place, leaving its padding where it is.
def valid_rows(self, lengths, t: int):
    steps = torch.arange(t).unsqueeze(0)
    n = lengths.unsqueeze(1)
    valid = steps < n
    return valid, torch.where(valid, n - 1 - steps, steps.expand_as(valid))

#for B in sequence_branches
# The {B} branch: a bidirectional LSTM, multi-head self-attention, the mean over time.
# {B}_fwd: the forward direction from a state (the streaming predictor's arrival work).
def {B}_fwd(self, x, h, c):
    return self.lstm_direction(x, h, c, self.{B}_lstm_weight_ih_l0, self.{B}_lstm_weight_hh_l0,
                               self.{B}_lstm_bias_ih_l0, self.{B}_lstm_bias_hh_l0)

def {B}_rev(self, x, h, c):
    return self.lstm_direction(x, h, c, self.{B}_lstm_weight_ih_l0_reverse, self.{B}_lstm_weight_hh_l0_reverse,
                               self.{B}_lstm_bias_ih_l0_reverse, self.{B}_lstm_bias_hh_l0_reverse)

def {B}_attention(self, fwd, rev, valid):
    return self.attention(fwd, rev, valid, self.{B}_attention_in_proj_weight, self.{B}_attention_in_proj_bias,
                          self.{B}_attention_out_proj_weight, self.{B}_attention_out_proj_bias,
                          self.{B}_heads, self.{B}_attention_scale)

# The reverse direction over the whole window (on the flipped sequence, as torch's own
# bidirectional layer runs it), the attention and the mean over time: what needs the
# whole window once the forward outputs `fwd` are there.
def {B}_finish(self, x, fwd):
    h0 = x.new_zeros([1, x.size(0), self.{B}_lstm_weight_hh_l0.size(1)])
    rev = self.{B}_rev(x.flip([1]), h0, h0)[0].flip([1])
    valid = x.new_ones([x.size(0), x.size(1)]) > 0
    return self.{B}_attention(fwd, rev, valid).mean(0)

def branch_{B}(self, x):
    h0 = x.new_zeros([1, x.size(0), self.{B}_lstm_weight_hh_l0.size(1)])
    return self.{B}_finish(x, self.{B}_fwd(x, h0, h0)[0])

# Windows padded at the end, each `lengths` rows long: the reverse direction runs on each
# window reversed within its length, the padding is masked as keys and left out of the
# time mean (each window gets what it gets alone).
def branch_{B}_masked(self, x, lengths):
    b = x.size(0)
    t = x.size(1)
    hidden = self.{B}_lstm_weight_hh_l0.size(1)
    valid, rev_index = self.valid_rows(lengths, t)
    gi = rev_index.unsqueeze(2)
    h0 = x.new_zeros([1, b, hidden])
    fwd = self.{B}_fwd(x, h0, h0)[0]
    rev = self.{B}_rev(x.gather(1, gi.expand([b, t, x.size(2)])), h0, h0)[0].gather(1, gi.expand([b, t, hidden]))
    a = self.{B}_attention(fwd, rev, valid)
    m = valid.transpose(0, 1).unsqueeze(2).type_as(a)
    return (a * m).sum(0) / lengths.unsqueeze(1).type_as(a)

#end
#if face
# Landmarks standardised per coordinate (frames without a face stay zero); elapsed time as is.
#if face_per_frame
# Each row's landmarks xyz [B, T, 3L] in the row's own reference: centred on their mean,
# divided by their RMS distance from it (model::LandmarksInOwnFrame computes the same for
# the training statistics). Rows without landmarks stay zero (the 1e-18 keeps the root and
# its gradient finite there).
def face_in_frame(self, xyz):
    p = xyz.reshape([xyz.size(0), xyz.size(1), xyz.size(2) // 3, 3])
    d = p - p.mean(2, True)
    r = (d.pow(2).sum(3).mean(2, True) + 1e-18).sqrt().unsqueeze(3)
    return (d / r).reshape([xyz.size(0), xyz.size(1), xyz.size(2)])

#endif
#if face_relative
# Each landmark as its displacement from the window's first row with landmarks (what a
# reach does, not where the person sits).
def face_prepare(self, face):
    k = face.size(2) - 1
    present = (face.narrow(2, 0, k).abs().sum(2) > 0).type_as(face)
    i = present.argmax(1).view([-1, 1, 1]).expand([face.size(0), 1, face.size(2)])
    return self.face_prepare_from(face, face.gather(1, i))

# Rows as they arrive, against a reference row `first` [B, 1, face_in] given by the caller
# (the streaming predictor holds the window's first row with landmarks).
def face_prepare_from(self, face, first):
    k = face.size(2) - 1
    xyz = face.narrow(2, 0, k)
    ref = first.narrow(2, 0, k)
    present = (xyz.abs().sum(2, True) > 0).type_as(xyz)
#if face_per_frame
    xyz = self.face_in_frame(xyz)
    ref = self.face_in_frame(ref)
#endif
    d = (xyz - ref).reshape([xyz.size(0), xyz.size(1), k // 3, 3])
    n = (d / self.face_sd).reshape([xyz.size(0), xyz.size(1), k]) * present
    return torch.cat([n, face.narrow(2, k, 1)], 2)

#endif
#if not face_relative
def face_prepare(self, face):
    k = face.size(2) - 1
    xyz = face.narrow(2, 0, k)
    present = (xyz.abs().sum(2, True) > 0).type_as(xyz)
#if face_per_frame
    xyz = self.face_in_frame(xyz)
#endif
    n = ((xyz.reshape([xyz.size(0), xyz.size(1), k // 3, 3]) - self.face_mean) / self.face_sd).reshape(
        [xyz.size(0), xyz.size(1), k]) * present
    return torch.cat([n, face.narrow(2, k, 1)], 2)

#endif
#endif
#if imu
def imu_prepare(self, imu):
    k = imu.size(2) - 1
    m = (imu.narrow(2, 0, k) - self.imu_mean) / self.imu_sd
    return torch.cat([m, imu.narrow(2, k, 1)], 2)

#endif
#if depth
# The depth branch: the paper's CNN (Table 2) on every frame to a latent vector, the
# frame's elapsed time joined to it, an LSTM over the frames. depth_frames(pixels) [N, H*W]
# in metres (0 = no reading) -> [N, latent]: one frame's work, as each frame arrives.
def depth_frames(self, pixels):
    dn = (pixels - self.depth_stats[0]) / self.depth_stats[1] * (pixels > 0).type_as(pixels)
    return self.depth_cnn(dn)

# Each frame as its change from the window's first frame `first` ([1, H*W] or one per row),
# where both have a reading (ModelConfig::depth_relative).
def depth_frames_relative(self, pixels, first):
    both = (pixels > 0).type_as(pixels) * (first > 0).type_as(pixels)
    return self.depth_cnn((pixels - first) / self.depth_stats[1] * both)

def depth_cnn(self, dn):
    x = dn.reshape([dn.size(0), 1, self.depth_height, self.depth_width])
    if self.depth_input_pool > 1:
        x = torch.avg_pool2d(x, [self.depth_input_pool, self.depth_input_pool])
    x = torch.max_pool2d(torch.relu(torch.conv2d(x, self.depth_conv1_weight, self.depth_conv1_bias)), self.depth_pool1)
    x = torch.dropout(x, self.depth_conv_dropout, self.training)
    x = torch.max_pool2d(torch.relu(torch.conv2d(x, self.depth_conv2_weight, self.depth_conv2_bias)), self.depth_pool2)
    x = torch.dropout(x, self.depth_conv_dropout, self.training)
    return torch.relu(torch.linear(x.flatten(1), self.depth_fc_weight, self.depth_fc_bias))

# The LSTM over rows [latent, elapsed] from a state (h, c): (out, h, c).
def depth_fwd(self, x, h, c):
    return self.lstm_direction(x, h, c, self.depth_lstm_weight_ih_l0, self.depth_lstm_weight_hh_l0,
                               self.depth_lstm_bias_ih_l0, self.depth_lstm_bias_hh_l0)

# Every frame's latent vector of depth rows [B, T, H*W + 1]: [B, T, latent].
def depth_latents(self, depth):
    b = depth.size(0)
    t = depth.size(1)
    hw = depth.size(2) - 1
    pixels = depth.narrow(2, 0, hw).reshape([b * t, hw])
#if depth_relative
    first = depth.narrow(2, 0, hw).narrow(1, 0, 1).expand([b, t, hw]).reshape([b * t, hw])
    latents = self.depth_frames_relative(pixels, first)
#endif
#if not depth_relative
    latents = self.depth_frames(pixels)
#endif
    return latents.reshape([b, t, latents.size(1)])

# The LSTM's hidden state after the window's last frame, from a zero state: [B, hidden].
def depth_finish(self, latents, elapsed):
    h0 = latents.new_zeros([1, latents.size(0), self.depth_lstm_weight_hh_l0.size(1)])
    return self.depth_fwd(torch.cat([latents, elapsed], 2), h0, h0)[1].squeeze(0)

# The same after each window's own last frame (windows padded at the end).
def depth_finish_masked(self, latents, elapsed, lengths):
    h0 = latents.new_zeros([1, latents.size(0), self.depth_lstm_weight_hh_l0.size(1)])
    out = self.depth_fwd(torch.cat([latents, elapsed], 2), h0, h0)[0]
    last = (lengths - 1).view([-1, 1, 1]).expand([out.size(0), 1, out.size(2)])
    return out.gather(1, last).squeeze(1)

def branch_depth(self, depth):
    return self.depth_finish(self.depth_latents(depth), depth.narrow(2, depth.size(2) - 1, 1))

def branch_depth_masked(self, depth, lengths):
    return self.depth_finish_masked(self.depth_latents(depth), depth.narrow(2, depth.size(2) - 1, 1), lengths)

#endif
# Late fusion: the branch outputs side by side. In training, each branch's output is zeroed
# for a sample with probability modality_dropout, at least one branch kept (ModDrop), so
# that the classifier learns to decide from every branch alone as well as together. The
# draws are on the CPU's generator whatever the device, so a run draws the same on each.
def fuse(self, parts: List[Tensor]):
    n = len(parts)
    if self.training and self.modality_dropout > 0.0 and n > 1:
        keep = torch.rand([parts[0].size(0), n]) >= self.modality_dropout
        none = keep.sum(1) == 0
        pick = torch.randint(n, [parts[0].size(0)])  # int64
        keep = keep.logical_or((torch.one_hot(pick, n) > 0).logical_and(none.unsqueeze(1)))
        keep = keep.to(parts[0].device)
        for i in range(n):
            parts[i] = parts[i] * keep.select(1, i).unsqueeze(1).to(parts[0].dtype)
    return torch.cat(parts, 1)

# The classifier: Linear, ReLU, Dropout per hidden layer, then the output Linear.
def classify(self, x):
#for L in classifier_hidden
    x = torch.dropout(torch.relu(torch.linear(x, self.classifier_{L}_weight, self.classifier_{L}_bias)),
                      self.classifier_{L}_dropout, self.training)
#end
    return torch.linear(x, self.classifier_{classifier_out}_weight, self.classifier_{classifier_out}_bias)

# Logits [B, K] of windows that all hold T rows.
def forward(self, face, imu, depth):
    parts: List[Tensor] = []
#if face
    parts.append(self.branch_face(self.face_prepare(face)))
#endif
#if imu
    parts.append(self.branch_imu(self.imu_prepare(imu)))
#endif
#if depth
    parts.append(self.branch_depth(depth))
#endif
    return self.classify(self.fuse(parts))

# Windows of different lengths, padded at the end (one length per window and modality; an
# absent modality's are ignored).
def forward_lengths(self, face, imu, depth, face_lengths, imu_lengths, depth_lengths):
    parts: List[Tensor] = []
#if face
    parts.append(self.branch_face_masked(self.face_prepare(face), face_lengths))
#endif
#if imu
    parts.append(self.branch_imu_masked(self.imu_prepare(imu), imu_lengths))
#endif
#if depth
    parts.append(self.branch_depth_masked(depth, depth_lengths))
#endif
    return self.classify(self.fuse(parts))

# The streaming predictor's decision from what ran as the inputs arrived: prepared rows and
# forward outputs per sequence branch, the depth LSTM's state after the window's last frame.
def forward_streamed(self, face_x, face_fwd, imu_x, imu_fwd, depth_h):
    parts: List[Tensor] = []
#if face
    parts.append(self.face_finish(face_x, face_fwd))
#endif
#if imu
    parts.append(self.imu_finish(imu_x, imu_fwd))
#endif
#if depth
    parts.append(depth_h.squeeze(0))
#endif
    return self.classify(self.fuse(parts))
