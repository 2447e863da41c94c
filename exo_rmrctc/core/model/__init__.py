"""The leg: anthropometry (the subject), modified-DH kinematics with the position limits and
end-stop margins, the rigid-body dynamics and its compiled kernels, joint friction, and the
URDF that carries the same frames and inertias."""
