"""The paper's reproduction and the closed-form validation (applications on top of the library)."""
