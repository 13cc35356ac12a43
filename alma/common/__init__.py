"""Shared maths with one home each: SO(3) and quaternion helpers, the one QP dispatch, named vector layouts."""
