"""Generated reference pages (docs/*.md): write them, or check that they are up to date.

One command-line shape for every generator (``--markdown`` writes the page, ``--check``
exits 1 naming the command when the page in the tree differs from what the code gives,
neither prints it), so a test and a user run the same thing. rospy-free.
"""
import argparse
import sys


def write_or_check(prog, path, text, argv=None, what=None):
    """The main() of a generator of ``path`` whose content is ``text``; returns the exit
    status (0, or 1 when ``--check`` finds the file stale)."""
    parser = argparse.ArgumentParser(prog=prog, description=what)
    parser.add_argument('--markdown', action='store_true', help='write %s' % path)
    parser.add_argument('--check', action='store_true',
                        help='exit 1 if %s is not up to date' % path)
    parser.add_argument('--out', help='file to write (default: %s)' % path)
    args = parser.parse_args(argv)
    path = args.out or path
    if args.check:
        try:
            with open(path) as fh:
                current = fh.read()
        except OSError:
            current = None
        if current != text:
            sys.stderr.write("%s is not up to date: run python -m apf_explorer.%s "
                             "--markdown\n" % (path, prog))
            return 1
        return 0
    if args.markdown:
        with open(path, 'w') as fh:
            fh.write(text)
        sys.stdout.write(path + '\n')
        return 0
    sys.stdout.write(text)
    return 0
