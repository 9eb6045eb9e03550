# DAgger with GraspNet on aerial-grasp (python -m aecom_gym.baselines.dagger): the settings
# the results' five seeds trained with. A flag of the same name overrides one.
AeCoM/aerial-grasp-v0:
  iterations: 6          # DAgger iterations after the teacher's
  teacher_episodes: 8    # iteration 0: episodes the teacher drives
  episodes: 6            # iteration i >= 1: episodes the network drives (teacher 0.5**i a step)
  epochs: 30             # fit passes over all labels after each iteration
  net: [256, 256]        # hidden layers
  lr: 1.0e-3             # Adam, cosine-annealed over each fit's epochs
  batch_size: 256
  step_gain: 0.05        # GraspTeacher's set-point step per step of error
