"""Validators of diviseme stages and heads, registered with UsdValidation; they report findings, never raise."""
