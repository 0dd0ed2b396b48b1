# Music-to-dance control branch (paper setting): frozen MotionCraft-Mix backbone, MC-Bench FineDance
# Stage 2 (docs/design.md §5-6): a copy of the first K = 3 blocks (authors' code for music; the paper says half),
# zero-initialised links, 35-dim music features, 120-frame windows stride 30, 10% condition dropout. The paper
# gives no stage-2 optimiser settings; we reuse stage 1's (Adam 2e-4 -> 2e-5 cosine, batch 64 per GPU).
# Needs the stage-1 model (recipe t2m/mix-mcbench) in runs/t2m-mix-mcbench/model. Writes runs/m2d-mcbench/branch.
# Paper ablation (Local-Unfreeze): model.init_args.unfreeze=local_parts (✓: hands) or all_parts
# (✗: every part encoder/decoder, the authors' code), or full; model.init_args.bridge=latent: D_m x D_m bridge.
modalities: [music]
seed_everything: 0
model:
  class_path: motioncraft.training.ControlTraining
  init_args:
    backbone: runs/t2m-mix-mcbench/model
    modality: music
    num_blocks: 3
    unfreeze: none
    cond_dropout: 0.1
    text_guidance_training: independent
    lr: 2.0e-4
    min_lr: 2.0e-5
    warmup_steps: 500
data:
  class_path: motioncraft.data.datamodule.MotionDataModule
  init_args:
    data_dir: data/mcbench/finedance
    modality: music
    window: 120
    stride: 30
    batch_size: 64
    num_workers: 8
trainer:
  max_steps: 100000
  accelerator: auto
  devices: auto
  strategy: auto
  precision: bf16-mixed
  default_root_dir: runs/m2d-mcbench
  log_every_n_steps: 50
  val_check_interval: 2000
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
    - class_path: motioncraft.training.ExportBranch
