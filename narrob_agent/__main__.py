"""``python -m narrob_agent`` runs the ``narrob`` command."""

from narrob_agent.cli import main

if __name__ == "__main__":
    main()
