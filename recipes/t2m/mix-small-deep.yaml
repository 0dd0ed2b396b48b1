# MotionCraft-Mix at size Small-deep (8 layers, 12x64): the paper's model-size ablation on all of MC-Bench
# Paper setting (docs/design.md §3-4): Adam 2e-4 -> 2e-5 cosine, batch 64 per GPU, 1000-step linear schedule,
# x0 prediction, 10% text dropout. The paper reports ~48 h on 8x V100; max_steps is our choice.
# Scale out with overrides, e.g. trainer.devices=8 trainer.num_nodes=2 (DDP via Lightning).
seed_everything: 0
model:
  class_path: motioncraft.training.TextToMotionTraining
  init_args:
    size: small-deep
    text_backend: clip
    text_width: 512
    lr: 2.0e-4
    min_lr: 2.0e-5
    cond_dropout: 0.1
data:
  class_path: motioncraft.data.datamodule.MotionDataModule
  init_args:
    data_dir:
      - data/mcbench/humanml3d
      - data/mcbench/beat2
      - data/mcbench/finedance
    task: t2m
    # Mixed sampling: the authors' choice. The paper does not say how the datasets are mixed; the authors' code
    # (github.com/cure-lab/MotionCraft, configs/_base_/datasets/motionx_mix_bs128.py) repeats HumanML3D 100x per
    # clip, FineDance 2000x per song and BEAT2 100x per 64-frame window cut every 20 frames (5 draws per frame).
    # Each draw is one 40-196-frame crop. Other choices: sampling: items (one crop per sequence per epoch),
    # sequence or frame. The authors used BEAT2 speaker 2 only ('data build beat2 --speakers 2').
    sampling: weighted
    weights:
      humanml3d: {rate: 100, per: sequence}
      beat2: {rate: 5, per: frame}
      finedance: {rate: 2000, per: sequence}
    batch_size: 64
    min_frames: 40
    max_frames: 196
    num_workers: 8
trainer:
  max_steps: 300000
  accelerator: auto
  devices: auto
  strategy: auto
  precision: bf16-mixed
  default_root_dir: runs/t2m-mix-small-deep
  log_every_n_steps: 50
  val_check_interval: 5000
  check_val_every_n_epoch: null
  gradient_clip_val: 1.0
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: logs}
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: tb}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {dirpath: "${trainer.default_root_dir}/checkpoints", save_last: true, every_n_train_steps: 5000, save_top_k: -1}
    - class_path: lightning.pytorch.callbacks.RichProgressBar
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: motioncraft.training.ExportModel
