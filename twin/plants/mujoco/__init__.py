"""The MuJoCo twin: the model composed from the files (`mjcf`, `names`), the
sheet models (`sheets`), the nips' creep law (`nip_law`, `nips`), the no-slip kinematics
beside it (`side_by_side`) and the plant (`plant`)."""
