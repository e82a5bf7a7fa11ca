"""What a test of bad input asserts of the CLI: exit 2, nothing on stdout, one line on stderr."""


def one_line_exit_2(argv, capsys) -> str:
    """Run ``symrl ARGV`` in this process; assert exit 2, an empty stdout and one stderr line; return it."""
    from symrl.cli import main

    capsys.readouterr()
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1, err
    return err.strip()
