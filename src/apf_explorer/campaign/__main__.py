"""``python -m apf_explorer.campaign run CAMPAIGN.yaml --out DIR [--scheduler ADDRESS]
[--workers N]`` and ``python -m apf_explorer.campaign report DIR``.

``run`` exits 0 when every run is done (whatever its success), 1 when some ended in
error, 130 when interrupted (run it again to resume), 2 for bad input; ``report`` exits
0, or 1 when the campaign sets ``goals: true`` and they are missed.
"""
import sys

from apf_explorer.errors import ArgumentParser, run_main


def parse_args(argv):
    p = ArgumentParser(prog="python -m apf_explorer.campaign",
                       description="Campaigns of whole missions on Dask distributed.")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run the campaign's runs not yet done in DIR")
    r.add_argument("campaign", help="campaign YAML file")
    r.add_argument("--out", required=True, metavar="DIR",
                   help="the campaign folder (made, or resumed when it exists)")
    r.add_argument("--scheduler", metavar="ADDRESS",
                   help="a Dask scheduler (tcp://host:port, or a scheduler file); default: "
                        "a LocalCluster on this machine")
    r.add_argument("--workers", type=int, metavar="N",
                   help="LocalCluster workers (default one per 2 cores); 0: one mission "
                        "after another in this process, without Dask")
    r.add_argument("--no-report", action="store_true", help="do not write report.md after")
    q = sub.add_parser("report", help="success rates, distributions, figures, report.md")
    q.add_argument("dir", metavar="DIR", help="the campaign folder")
    args = p.parse_args(argv)
    if args.command == "run" and args.workers is not None:
        if args.workers < 0:
            p.error("--workers %d: expected 0 or more" % args.workers)
        if args.scheduler:
            p.error("--workers is for the LocalCluster: the cluster at --scheduler has its own")
    return args


def main(argv=None):
    from apf_explorer.campaign import report as rp
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.command == "report":
        return rp.main(args.dir)
    from apf_explorer.campaign.runner import run_campaign
    from apf_explorer.campaign.spec import load_campaign
    campaign = load_campaign(args.campaign)
    counts = run_campaign(campaign, args.out, args.scheduler, args.workers)
    if counts["interrupted"]:
        return 130
    if not args.no_report:
        rp.write(args.out)
    return 1 if counts["errors"] else 0


if __name__ == "__main__":
    run_main(main, "campaign")
