"""Network building blocks of the policy (torch), one per file."""
