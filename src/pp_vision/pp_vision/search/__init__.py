"""The cluttered-frame ball search and its tools: candidate cues (`candidates`), ball
presets (`presets`) and their calibration from labelled images (`ball_calibration`), the
per-stream search of the detector node (`stream_search`), the learned heatmap cue
(`learned_cue`, inference with cv2.dnn; `learned_train`, its torch training) and the
offline `pp detect` runner (`detect_run`)."""
