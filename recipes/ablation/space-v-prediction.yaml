# Ablation row space-v-prediction: the default model space with a v-predicting backbone (x̂0 = √ᾱ x_t − √(1−ᾱ) v̂), Tiny (4, 64), synthetic data
# The backbone's output is read out as x0 through the noisy input, so detail already in x_t passes through at low noise; the loss still prices x0.
# Model-space ablation (benchmarks/RESULTS.md); run every row with 'motioncraft ablate --data data/synth --evaluator runs/eval-synth/evaluator
# --out runs/ablation' (it overrides data_dir, default_root_dir and max_steps), or this row alone with
# 'motioncraft fit --recipe ablation/space-v-prediction'. All rows share the data, optimiser and step budget, so only the
# switched component differs: 400 steps of 16 clips.
seed_everything: 0
model:
  class_path: motioncraft.training.TextToMotionTraining
  init_args:
    size: tiny
    backbone: {static_graph: true, dynamic_graph: true}
    text_backend: minilm
    text_width: 256
    lr: 2.0e-4
    min_lr: 2.0e-5
    warmup_steps: 20
    cond_dropout: 0.1
    prediction: v
data:
  class_path: motioncraft.data.datamodule.MotionDataModule
  init_args:
    data_dir: data/synth
    task: t2m
    batch_size: 16
    min_frames: 40
    max_frames: 196
    num_workers: 0
trainer:
  max_steps: 400
  accelerator: auto
  devices: 1
  precision: 32-true
  default_root_dir: runs/ablation/space-v-prediction
  log_every_n_steps: 10
  val_check_interval: 200
  check_val_every_n_epoch: null
  gradient_clip_val: 1.0
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: logs}
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: "${trainer.default_root_dir}", name: tb}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {dirpath: "${trainer.default_root_dir}/checkpoints", save_last: true, every_n_train_steps: 200, save_top_k: -1}
    - class_path: lightning.pytorch.callbacks.RichProgressBar
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: motioncraft.training.ExportModel
