"""Verification cases of spgfem, one module per case (see :mod:`verification.harness`)."""
